#!/usr/bin/env bash
# Start the recorder alone: scripts/recorder.sh [CONFIG] [--out DIR] [RUN OPTIONS] [ROS ARGS...]
# It records the graph's topics into a rosbag2 MCAP bag (default runs/<UTC timestamp>/), with
# CONFIG and the run options stored in it. Start the plant with --record so that it waits for it.
exec "$(dirname "${BASH_SOURCE[0]}")/_run_node.sh" recorder "$@"
