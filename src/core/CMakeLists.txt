cogdrive_module(core
  SOURCES src/error.cpp src/scenario.cpp src/file_util.cpp src/interaction_mode.cpp
          src/forecast.cpp src/box.cpp
  DEPS Threads::Threads)
