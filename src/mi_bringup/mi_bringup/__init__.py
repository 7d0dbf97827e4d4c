"""Launch files, parameters, bag record/replay and the mi command line."""
