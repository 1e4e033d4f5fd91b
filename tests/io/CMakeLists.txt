kinemo_add_test(io_test
  SOURCES readers_test.cc c3d_storage_test.cc roundtrip_test.cc uiprmd_test.cc bvh_test.cc malformed_test.cc
          openpose_test.cc angle_table_test.cc
  DEPS kinemo::io)
