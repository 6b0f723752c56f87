cogdrive_module(core
  SOURCES src/error.cpp src/scenario.cpp src/file_util.cpp
  DEPS Threads::Threads)
