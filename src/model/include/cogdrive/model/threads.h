// cogdrive/model/threads.h — one place that sets the CPU thread pools of the model (no
// LibTorch in this header).
//
// LibTorch runs elementwise work on its OpenMP pool and matrix products in OpenBLAS. Debian's
// OpenBLAS is the pthread build with its own pool, which ignores torch::set_num_threads: left
// alone, both pools spin on the same cores. SetComputeThreads gives torch's pool `n` threads
// and OpenBLAS ONE: the model's GEMMs are small (width 64-128), and measured on 2 cores a
// 2 + 2 split made a tiny training step ~20x slower (busy-waiting pools) than 2 + 1.
// OPENBLAS_CORETYPE from the environment is left as it is.
//
// Shared machines: libgomp's default wait policy spins, so with torch threads = 2 on cores
// that other processes also use, every parallel region waits for a descheduled thread. Measured
// on the 64-agent / 160-lane bench scene with another job on one core: 513 ms per scene with
// the default policy, 17.4 ms with OMP_WAIT_POLICY=PASSIVE, 18.3 ms with 1 thread
// (docs/MODEL.md). libgomp reads the policy when it loads, so it can only be set in the
// environment: export OMP_WAIT_POLICY=PASSIVE, or use 1 thread.
//
// Inference uses the second core differently: ModelPredictor with threads = n keeps torch's
// pool at 1 thread and runs each forward pass in n concurrent row blocks
// (CogDriveNet::SetCpuWorkers), which wait on futures instead of spinning: 9.0 ms per 64/160
// scene on 2 cores vs 12.9 ms with 2 OpenMP threads (docs/BENCHMARKS.md).
#pragma once

#include <cstddef>

namespace cogdrive::model {

// Torch's pool gets n threads (n <= 0: the number of hardware threads), OpenBLAS
// blas_threads (>= 1; ignored without OpenBLAS). Each GEMM is one BLAS call, so with
// blas_threads = 1 the matrix products use one core whatever n is.
void SetComputeThreads(int n, int blas_threads = 1);
// Threads OpenBLAS uses now (1 when OpenBLAS is not linked).
int OpenBlasThreads();

// Process-wide CPU runtime settings for the model's many short-lived ~1 MB tensors.
struct CpuRuntimeOptions {
  // glibc malloc: blocks up to this size come from the heap instead of their own mmap, and
  // the heap is trimmed (memory handed back to the kernel) only when this much is free at
  // its top. glibc's defaults (128 KiB, rising to at most 32 MiB; trim at twice that) make
  // every forward pass map, fault in and unmap its activations again: measured on the
  // 64-agent / 160-lane bench scene, 72 ms per scene with the defaults vs 20 ms with these
  // values (docs/MODEL.md). Costs: freed memory stays in the process (the peak of one
  // forward / training step, tens of MB at the shipped size). 0 leaves glibc's default.
  std::size_t malloc_mmap_threshold_bytes = std::size_t{1} << 30;   // 1 GiB
  std::size_t malloc_trim_threshold_bytes = std::size_t{1} << 30;   // 1 GiB
  std::size_t malloc_top_pad_bytes = std::size_t{64} << 20;         // 64 MiB grown per brk
  // Flush denormal floats to zero (FTZ/DAZ) on the calling thread and torch's pool: tiny
  // activations made some elementwise kernels ~20x slower (16 vs 19 ms per bench scene).
  bool flush_denormals = true;
};
// Applies the options once per process (later calls do nothing). The glibc settings are
// skipped when the environment already sets MALLOC_MMAP_THRESHOLD_ / MALLOC_TRIM_THRESHOLD_
// (so they can be compared from outside) or COGDRIVE_MALLOC_DEFAULTS=1 is set; they are a
// no-op without glibc. Called by ModelPredictor and the training loop.
void ConfigureCpuRuntime(const CpuRuntimeOptions& options = {});

}  // namespace cogdrive::model
