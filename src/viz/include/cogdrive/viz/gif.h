// cogdrive/viz/gif.h — animated GIFs (through giflib) from canvas frames: closed-loop runs
// as animations that play in any browser or README.
//
// Frames are 8-bit RGB images of one size (Canvas::Rgb). At Write, one global 256-colour
// palette is chosen from the most frequent colours of all frames (5 bits per channel), and
// every pixel is mapped to its nearest palette entry: our figures are flat-coloured, so the
// few hundred most common colours reproduce them closely (anti-aliased edges snap to the
// nearest colour). The file loops forever and is written through a temporary + rename.
//
// Example:
//   cogdrive::viz::GifAnimation gif(600, 600);
//   for (...) { Canvas c({.width_px = 600, .height_px = 600}); ...; gif.AddFrame(c.Rgb(), 10); }
//   gif.Write("run.gif");   // 10 cs = 0.1 s per frame
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace cogdrive::viz {

class GifAnimation {
 public:
  // Throws cogdrive::ConfigError when a side is outside 1..16384 px.
  GifAnimation(int width_px, int height_px);

  // delay in centiseconds (GIF's unit; 2..655 are honoured by browsers). Throws
  // cogdrive::ConfigError when rgb does not hold width * height * 3 bytes.
  void AddFrame(std::vector<uint8_t> rgb, int delay_cs);
  int num_frames() const { return static_cast<int>(frames_.size()); }

  // Throws cogdrive::Error naming the path when it cannot be written, ConfigError when
  // there is no frame.
  void Write(const std::string& path) const;

 private:
  int width_, height_;
  std::vector<std::vector<uint8_t>> frames_;
  std::vector<int> delays_;
};

}  // namespace cogdrive::viz
