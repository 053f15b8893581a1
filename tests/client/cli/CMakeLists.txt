# Tests for client/cli/, the commands behind depthctl.
depth_add_gtest(client_cli_test SOURCES bench_command_test.cc eval_dataset_test.cc
  frame_source_test.cc gt_metrics_test.cc LIBS depthctl_commands)
