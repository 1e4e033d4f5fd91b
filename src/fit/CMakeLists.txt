kinemo_add_module(fit
  SOURCES kinematic_model.cc frame_fitter.cc fit_motion.cc export.cc validation.cc
  DEPS kinemo::core kinemo::io kinemo::optim)
