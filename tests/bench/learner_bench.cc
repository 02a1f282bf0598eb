// Speed of the ESN hot paths, single core (run with taskset -c 0).
//   generate: 2,000 closed-loop steps from a trained model;
//   train:    teacher-forced run over 2,000 samples (100 washout) + ridge solve,
//             on a copy of the reservoir (TrainPredictor);
//   fit:      the same, in place on one reservoir (FitPredictor, what the
//             Python ESN's fit does; tests/bench/learner_python_bench.py).
// Reservoir construction (random W and its spectral radius) is not timed.
#include <benchmark/benchmark.h>

#include "learner/conceptor.h"
#include "learner/esn.h"
#include "learner/kernels.h"
#include "learner/signals.h"

namespace dl = direx::learner;

namespace {

dl::EsnParams Params(int n, double density) {
  dl::EsnParams p;
  p.reservoir_size = n;
  p.density = density;
  p.leak_rate = 0.3;
  p.spectral_radius = 1.1;
  p.input_scaling = 0.5;
  p.bias_scaling = 0.5;
  p.ridge = 1e-6;
  p.washout = 100;
  p.readout_uses_input = true;
  p.seed = 1;
  return p;
}

void BM_Generate(benchmark::State& st) {
  const int n = static_cast<int>(st.range(0));
  const double density = static_cast<double>(st.range(1)) / 100.0;
  const Eigen::RowVectorXd mg = dl::MackeyGlass(2100, 1);
  dl::EsnState trained;
  const dl::EsnModel m = dl::TrainPredictor(dl::MakeReservoir(Params(n, density)), mg, &trained);
  st.SetLabel(dl::RecurrentKernel(m));
  Eigen::MatrixXd out(1, 2000);
  for (auto _ : st) {
    dl::EsnState s = trained;
    dl::Generate(m, s, out);
    benchmark::DoNotOptimize(out.data());
  }
  st.counters["steps/s"] = benchmark::Counter(2000.0 * static_cast<double>(st.iterations()),
                                              benchmark::Counter::kIsRate);
}

void BM_Train(benchmark::State& st) {
  const int n = static_cast<int>(st.range(0));
  const double density = static_cast<double>(st.range(1)) / 100.0;
  const Eigen::RowVectorXd mg = dl::MackeyGlass(2101, 1);
  const dl::EsnModel res = dl::MakeReservoir(Params(n, density));
  st.SetLabel(dl::RecurrentKernel(res));
  for (auto _ : st) {
    dl::EsnState s;
    const dl::EsnModel m = dl::TrainPredictor(res, mg, &s);
    benchmark::DoNotOptimize(m.W_out.data());
  }
}

void BM_Fit(benchmark::State& st) {
  const int n = static_cast<int>(st.range(0));
  const double density = static_cast<double>(st.range(1)) / 100.0;
  const Eigen::RowVectorXd mg = dl::MackeyGlass(2101, 1);
  dl::EsnModel m = dl::MakeReservoir(Params(n, density));
  st.SetLabel(dl::RecurrentKernel(m));
  dl::EsnState s;
  for (auto _ : st) {
    dl::FitPredictor(m, mg, &s);
    benchmark::DoNotOptimize(m.W_out.data());
  }
}

// 2,000 sparse products W x alone (N = 1000, 10 %), as in generate:
// arg 0 = Eigen's compressed rows (SparseMatVec(W_sparse)), 1 = the padded
// layout with 16-bit columns (AVX2), 2 = the windowed layout (AVX-512; what
// Step uses when the CPU has it).
void BM_SparseMatVec(benchmark::State& st) {
  const dl::EsnModel m = dl::MakeReservoir(Params(1000, 0.1));
  const dl::PaddedSparse padded = dl::PadSparse(m.W_sparse);
  const dl::WindowedSparse windowed = dl::WindowSparse(m.W_sparse);
  if (st.range(0) == 2 && !dl::HasAvx512()) {
    st.SkipWithError("no AVX-512 on this CPU");
    return;
  }
  Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(1000, -0.5, 0.5), y(1000);
  for (auto _ : st) {
    for (int t = 0; t < 2000; ++t) {
      if (st.range(0) == 0) {
        dl::SparseMatVec(m.W_sparse, x, y);
      } else if (st.range(0) == 1) {
        dl::SparseMatVec(padded, x.data(), y.data());
      } else {
        dl::SparseMatVec(windowed, x.data(), y.data());
      }
      benchmark::DoNotOptimize(y.data());
    }
  }
}

void BM_ConceptorStep(benchmark::State& st) {
  const int n = static_cast<int>(st.range(0));
  dl::EsnParams p = Params(n, 1.0);
  p.leak_rate = 1.0;
  const dl::ConceptorNetwork net =
      dl::LoadPatterns(dl::MakeReservoir(p), {dl::Sine(1500, 8.83), dl::Sine(1500, 9.83)},
                       {"a", "b"}, {10, 10}, dl::LoadingParams{});
  dl::ConceptorState s = dl::MakeConceptorState(net);
  Eigen::MatrixXd out(1, 2000);
  for (auto _ : st) {
    dl::Regenerate(net, s, out);
    benchmark::DoNotOptimize(out.data());
  }
}

}  // namespace

BENCHMARK(BM_Generate)
    ->Args({100, 100})
    ->Args({1000, 100})
    ->Args({1000, 10})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Train)
    ->Args({100, 100})
    ->Args({1000, 100})
    ->Args({1000, 10})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Fit)
    ->Args({100, 100})
    ->Args({1000, 100})
    ->Args({1000, 10})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SparseMatVec)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ConceptorStep)->Arg(100)->Arg(1000)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
