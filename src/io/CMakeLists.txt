cogdrive_module(io
  SOURCES src/parquet.cpp src/parquet_writer.cpp src/av2.cpp src/interaction.cpp src/utm_projection.cpp src/interaction_export.cpp src/dataset.cpp src/shard.cpp src/scene_summary.cpp
  DEPS cogdrive::core cogdrive::map
       nlohmann_json::nlohmann_json PkgConfig::PUGIXML PkgConfig::PROJ PkgConfig::ZSTD
       ZLIB::ZLIB snappy_dep)
# created_by of the files parquet_writer.cpp writes.
target_compile_definitions(cogdrive_io PRIVATE COGDRIVE_VERSION="${PROJECT_VERSION}")
