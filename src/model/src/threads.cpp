#include "cogdrive/model/threads.h"

#include <ATen/Parallel.h>

#include <algorithm>
#include <thread>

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

int OpenBlasThreads() {
#ifdef COGDRIVE_HAVE_OPENBLAS
  return openblas_get_num_threads();
#else
  return 1;
#endif
}

}  // namespace cogdrive::model
