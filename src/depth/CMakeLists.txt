# depth: camera model, RGB-D recordings, 2D->3D lifting, the fit's depth observation,
# OpenNI2 capture (optional) and the depth-camera simulator. See docs/DEPTH.md.

# OpenCV does the image I/O (16-bit PNG depth, colour PNG/JPEG) and reads OpenCV YAML
# calibration files; the module cannot work without it.
find_package(OpenCV REQUIRED COMPONENTS core imgcodecs imgproc calib3d)
set(KINEMO_HAVE_OPENCV 1 CACHE INTERNAL "OpenCV found (depth module)")

# OpenNI2 live capture: option -> find -> feature = requested AND found (STYLE.md, CMake).
set(kinemo_openni2_found FALSE)
if(KINEMO_WITH_OPENNI2)
  find_package(PkgConfig QUIET)
  if(PkgConfig_FOUND)
    pkg_check_modules(KINEMO_OPENNI2 QUIET IMPORTED_TARGET libopenni2)
  endif()
  if(KINEMO_OPENNI2_FOUND)
    set(kinemo_openni2_found TRUE)
    set(kinemo_openni2_target PkgConfig::KINEMO_OPENNI2)
  else()
    find_path(KINEMO_OPENNI2_INCLUDE_DIR OpenNI.h PATH_SUFFIXES openni2)
    find_library(KINEMO_OPENNI2_LIBRARY OpenNI2)
    if(KINEMO_OPENNI2_INCLUDE_DIR AND KINEMO_OPENNI2_LIBRARY)
      add_library(kinemo_openni2_imported UNKNOWN IMPORTED)
      set_target_properties(kinemo_openni2_imported PROPERTIES
        IMPORTED_LOCATION ${KINEMO_OPENNI2_LIBRARY}
        INTERFACE_INCLUDE_DIRECTORIES ${KINEMO_OPENNI2_INCLUDE_DIR})
      set(kinemo_openni2_found TRUE)
      set(kinemo_openni2_target kinemo_openni2_imported)
    endif()
  endif()
endif()
if(kinemo_openni2_found)
  set(KINEMO_HAVE_OPENNI2 1 CACHE INTERNAL "OpenNI2 capture built")
else()
  set(KINEMO_HAVE_OPENNI2 0 CACHE INTERNAL "OpenNI2 capture built")
endif()
add_feature_info(OpenNI2 kinemo_openni2_found "live RGB-D capture and .oni playback (kinemo capture)")

set(depth_sources
  camera.cc
  calibration_io.cc
  depth_image.cc
  registration.cc
  keypoints_json.cc
  recording.cc
  lifting.cc
  depth_observation.cc
  body_model.cc
  simulator.cc
  capture.cc
  experiment.cc
  recording_fit.cc)
if(kinemo_openni2_found)
  list(APPEND depth_sources openni2_source.cc)
endif()

kinemo_add_module(depth
  SOURCES ${depth_sources}
  DEPS kinemo::core kinemo::io kinemo::fit
  PRIVATE_DEPS ${OpenCV_LIBS} nlohmann_json::nlohmann_json fmt::fmt)
target_include_directories(kinemo_depth SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
if(kinemo_openni2_found)
  target_link_libraries(kinemo_depth PRIVATE ${kinemo_openni2_target})
endif()
