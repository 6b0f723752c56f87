// cogdrive/model/threads.h — one place that sets the CPU thread pools of the model (no
// LibTorch in this header).
//
// LibTorch runs elementwise work on its OpenMP pool and matrix products in OpenBLAS. Debian's
// OpenBLAS is the pthread build with its own pool, which ignores torch::set_num_threads: left
// alone, both pools spin on the same cores. SetComputeThreads gives torch's pool `n` threads
// and OpenBLAS ONE: the model's GEMMs are small (width 64-128), and measured on 2 cores a
// 2 + 2 split made a tiny training step ~20x slower (busy-waiting pools) than 2 + 1.
// OPENBLAS_CORETYPE from the environment is left as it is.
#pragma once

namespace cogdrive::model {

// Torch's pool gets n threads (n <= 0: the number of hardware threads), OpenBLAS
// blas_threads (>= 1; ignored without OpenBLAS). Each GEMM is one BLAS call, so with
// blas_threads = 1 the matrix products use one core whatever n is.
void SetComputeThreads(int n, int blas_threads = 1);
// Threads OpenBLAS uses now (1 when OpenBLAS is not linked).
int OpenBlasThreads();

}  // namespace cogdrive::model
