cogdrive_module(viz
  SOURCES src/canvas.cpp src/scene_render.cpp src/forecast_render.cpp src/gif.cpp
  DEPS cogdrive::core cogdrive::map PkgConfig::CAIRO GIF::GIF)
