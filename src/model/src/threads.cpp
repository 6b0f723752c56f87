#include "cogdrive/model/threads.h"

#include <ATen/Parallel.h>

#include <ATen/Context.h>

#include <algorithm>
#include <cstdlib>
#include <mutex>
#include <thread>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

#ifdef COGDRIVE_HAVE_OPENBLAS
extern "C" {
void openblas_set_num_threads(int num_threads);
int openblas_get_num_threads(void);
}
#endif

namespace cogdrive::model {

void SetComputeThreads(int n, int blas_threads) {
  if (n <= 0) n = std::max(1u, std::thread::hardware_concurrency());
  at::set_num_threads(n);
#ifdef COGDRIVE_HAVE_OPENBLAS
  openblas_set_num_threads(std::max(1, blas_threads));
#else
  (void)blas_threads;
#endif
}

void ConfigureCpuRuntime(const CpuRuntimeOptions& o) {
  static std::once_flag once;
  std::call_once(once, [&o]() {
#if defined(__GLIBC__)
    const char* defaults = std::getenv("COGDRIVE_MALLOC_DEFAULTS");
    const bool from_env = std::getenv("MALLOC_MMAP_THRESHOLD_") || std::getenv("MALLOC_TRIM_THRESHOLD_") ||
                          (defaults && std::string(defaults) == "1");
    if (!from_env) {
      if (o.malloc_mmap_threshold_bytes) mallopt(M_MMAP_THRESHOLD, static_cast<int>(std::min<size_t>(o.malloc_mmap_threshold_bytes, 1u << 30)));
      if (o.malloc_trim_threshold_bytes) mallopt(M_TRIM_THRESHOLD, static_cast<int>(std::min<size_t>(o.malloc_trim_threshold_bytes, 1u << 30)));
      if (o.malloc_top_pad_bytes) mallopt(M_TOP_PAD, static_cast<int>(std::min<size_t>(o.malloc_top_pad_bytes, 1u << 30)));
    }
#endif
    if (o.flush_denormals) {
      at::globalContext().setFlushDenormal(true);
      // FTZ/DAZ are per-thread CPU flags: set them on every thread of torch's pool too (one
      // chunk per thread with grain 1).
      const int64_t n = at::get_num_threads();
      at::parallel_for(0, n, 1, [](int64_t, int64_t) { at::globalContext().setFlushDenormal(true); });
    }
  });
}

int OpenBlasThreads() {
#ifdef COGDRIVE_HAVE_OPENBLAS
  return openblas_get_num_threads();
#else
  return 1;
#endif
}

}  // namespace cogdrive::model
