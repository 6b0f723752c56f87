// Animated GIF writer over giflib (see gif.h).
#include "cogdrive/viz/gif.h"

#include <gif_lib.h>

#include <algorithm>
#include <array>
#include <filesystem>
#include <numeric>

#include "cogdrive/core/error.h"
#include "cogdrive/core/file_util.h"

namespace cogdrive::viz {

namespace {

constexpr int kMaxSidePx = 16384;
constexpr int kPaletteSize = 256;
constexpr int kBins = 1 << 15;  // 5 bits per channel

int BinOf(const uint8_t* p) { return ((p[0] >> 3) << 10) | ((p[1] >> 3) << 5) | (p[2] >> 3); }

// Chooses the palette and maps every 15-bit bin to its nearest palette entry.
struct Palette {
  std::vector<GifColorType> colors;
  std::vector<uint8_t> index_of_bin;  // kBins

  explicit Palette(const std::vector<std::vector<uint8_t>>& frames) {
    std::vector<uint64_t> count(kBins, 0);
    std::vector<std::array<uint64_t, 3>> sum(kBins, {0, 0, 0});
    for (const auto& f : frames)
      for (size_t i = 0; i + 2 < f.size(); i += 3) {
        const int b = BinOf(&f[i]);
        ++count[b];
        for (int k = 0; k < 3; ++k) sum[b][k] += f[i + k];
      }
    std::vector<int> bins(kBins);
    std::iota(bins.begin(), bins.end(), 0);
    std::stable_sort(bins.begin(), bins.end(), [&](int a, int b) { return count[a] > count[b]; });
    for (int b : bins) {
      if (count[b] == 0 || static_cast<int>(colors.size()) == kPaletteSize) break;
      GifColorType c;  // the mean colour of the bin
      c.Red = static_cast<GifByteType>(sum[b][0] / count[b]);
      c.Green = static_cast<GifByteType>(sum[b][1] / count[b]);
      c.Blue = static_cast<GifByteType>(sum[b][2] / count[b]);
      colors.push_back(c);
    }
    if (colors.empty()) colors.push_back(GifColorType{255, 255, 255});
    while (colors.size() < kPaletteSize) colors.push_back(colors.back());  // giflib wants 2^n
    index_of_bin.assign(kBins, 0);
    for (int b = 0; b < kBins; ++b) {
      if (count[b] == 0) continue;
      const int r = ((b >> 10) & 31) * 8 + 4, g = ((b >> 5) & 31) * 8 + 4, bl = (b & 31) * 8 + 4;
      int best = 0;
      long best_d = -1;
      for (int i = 0; i < kPaletteSize; ++i) {
        const long dr = r - colors[i].Red, dg = g - colors[i].Green, db = bl - colors[i].Blue;
        const long d = 3 * dr * dr + 4 * dg * dg + 2 * db * db;  // rough perceptual weights
        if (best_d < 0 || d < best_d) best_d = d, best = i;
      }
      index_of_bin[b] = static_cast<uint8_t>(best);
    }
  }
};

struct GifCloser {
  GifFileType* gif = nullptr;
  ~GifCloser() {
    if (gif) {
      int err = 0;
      EGifCloseFile(gif, &err);
    }
  }
};

}  // namespace

GifAnimation::GifAnimation(int width_px, int height_px) : width_(width_px), height_(height_px) {
  if (width_px < 1 || height_px < 1 || width_px > kMaxSidePx || height_px > kMaxSidePx)
    throw ConfigError("gif size", "expected 1..16384 px per side, got " + std::to_string(width_px) +
                                      "x" + std::to_string(height_px));
}

void GifAnimation::AddFrame(std::vector<uint8_t> rgb, int delay_cs) {
  if (rgb.size() != static_cast<size_t>(width_) * height_ * 3)
    throw ConfigError("gif frame", "expected " + std::to_string(width_) + "x" +
                                       std::to_string(height_) + " RGB bytes, got " +
                                       std::to_string(rgb.size()));
  frames_.push_back(std::move(rgb));
  delays_.push_back(std::clamp(delay_cs, 2, 65535));
}

void GifAnimation::Write(const std::string& path) const {
  if (frames_.empty()) throw ConfigError("gif", path + ": no frames to write");
  const Palette palette(frames_);
  AtomicFile file(path);
  int err = 0;
  GifCloser closer;
  closer.gif = EGifOpenFileName(file.temp_path().c_str(), false, &err);
  auto fail = [&](const char* what) {
    const int code = closer.gif ? closer.gif->Error : err;
    throw Error(path + ": cannot write GIF (" + what + "): " + GifErrorString(code));
  };
  if (!closer.gif) fail("open");
  EGifSetGifVersion(closer.gif, true);
  ColorMapObject* map = GifMakeMapObject(kPaletteSize, palette.colors.data());
  if (!map) fail("palette");
  const int status = EGifPutScreenDesc(closer.gif, width_, height_, 8, 0, map);
  GifFreeMapObject(map);
  if (status != GIF_OK) fail("screen descriptor");
  // Loop forever (the NETSCAPE2.0 application extension).
  if (EGifPutExtensionLeader(closer.gif, APPLICATION_EXT_FUNC_CODE) != GIF_OK ||
      EGifPutExtensionBlock(closer.gif, 11, "NETSCAPE2.0") != GIF_OK ||
      EGifPutExtensionBlock(closer.gif, 3, "\x01\x00\x00") != GIF_OK ||
      EGifPutExtensionTrailer(closer.gif) != GIF_OK)
    fail("loop extension");
  std::vector<GifPixelType> line(width_);
  for (size_t f = 0; f < frames_.size(); ++f) {
    GraphicsControlBlock gcb;
    gcb.DisposalMode = DISPOSAL_UNSPECIFIED;
    gcb.UserInputFlag = false;
    gcb.DelayTime = delays_[f];
    gcb.TransparentColor = NO_TRANSPARENT_COLOR;
    GifByteType ext[4];
    const size_t n = EGifGCBToExtension(&gcb, ext);
    if (EGifPutExtension(closer.gif, GRAPHICS_EXT_FUNC_CODE, static_cast<int>(n), ext) != GIF_OK)
      fail("frame delay");
    if (EGifPutImageDesc(closer.gif, 0, 0, width_, height_, false, nullptr) != GIF_OK)
      fail("image descriptor");
    const uint8_t* rgb = frames_[f].data();
    for (int y = 0; y < height_; ++y) {
      for (int x = 0; x < width_; ++x)
        line[x] = palette.index_of_bin[BinOf(rgb + (static_cast<size_t>(y) * width_ + x) * 3)];
      if (EGifPutLine(closer.gif, line.data(), width_) != GIF_OK) fail("pixels");
    }
  }
  GifFileType* gif = closer.gif;
  closer.gif = nullptr;
  if (EGifCloseFile(gif, &err) != GIF_OK)
    throw Error(path + ": cannot write GIF (close): " + GifErrorString(err));
  // giflib creates the file owner-only (0600); give it the usual rw-r--r-- like our PNGs.
  std::error_code ec;
  std::filesystem::permissions(file.temp_path(), std::filesystem::perms(0644), ec);
  file.Commit();
}

}  // namespace cogdrive::viz
