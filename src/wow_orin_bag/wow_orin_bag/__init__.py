"""rosbag2-compatible bags without the rosbag2 wheel: MCAP and SQLite (.db3) reading, MCAP
writing, a recorder and a replayer node, `info`, and `wow-orin-bag record|play|info`."""
