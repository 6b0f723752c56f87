cogdrive_module(generate
  SOURCES src/sumo_net.cpp src/sumo_run.cpp src/layouts.cpp src/generator.cpp src/selection.cpp
          src/parts.cpp src/scene_origin.cpp src/realism.cpp
  DEPS cogdrive::core cogdrive::map cogdrive::io PkgConfig::PUGIXML nlohmann_json::nlohmann_json
       Threads::Threads)
