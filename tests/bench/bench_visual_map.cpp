// The visual map per frame (issue 12 section 2: <= 2 ms for 100k visual vertices):
//   ./build/tests/bench/organbem_bench --benchmark_filter=VisualMap --benchmark_min_time=0.2
// A 100002-vertex icosphere (frequency 100) bound once to a 1442-vertex one (frequency 12, both radius 5 cm), outside
// the timed loop; one iteration = one frame: map_visual_into for a smooth displacement into buffers the caller
// allocated once. Args: visual vertices (rounded to an icosphere: 10k, in cache; 100k), normals (0/1). BM_VisualMap: Vertices (double,
// #P x 3); BM_VisualMapFloat: interleaved float buffers (a GPU vertex buffer); BM_VisualMapAllocating: map_visual,
// which returns a new matrix per frame. Counters: median / p99 per frame (us) over every iteration, of wall time and of
// the thread's CPU time (cpu_*: without the time the thread was preempted on a shared machine).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <map>
#include <vector>

#include <benchmark/benchmark.h>

#include "organbem/mesh_generate.hpp"
#include "organbem/visual_mapping.hpp"

namespace {

using organbem::SurfaceMesh;
using organbem::Vertices;

SurfaceMesh icosphere(int frequency) {
  organbem::MeshRecipe r;
  r.kind = "icosphere";
  r.params["frequency"] = {double(frequency)};
  r.params["radius"] = {0.05};
  return organbem::generate_mesh(r);
}

struct Fixture {
  SurfaceMesh physics, visual;
  organbem::VisualMapping mapping;
  Vertices u;  // a smooth physics displacement (a dent of 5 mm)
};

const Fixture& fixture(int visual_vertices) {
  static std::map<int, Fixture> cache;
  auto it = cache.find(visual_vertices);
  if (it != cache.end()) return it->second;
  Fixture f;
  f.physics = icosphere(12);
  f.visual = icosphere(std::max(1, static_cast<int>(std::lround(std::sqrt((visual_vertices - 2) / 10.0)))));
  f.mapping = organbem::bind_visual(f.physics, f.visual);
  f.u = Vertices::Zero(f.physics.vertices.rows(), 3);
  for (Eigen::Index v = 0; v < f.u.rows(); ++v)
    f.u(v, 2) = -0.005 * std::exp(-std::pow(f.physics.vertices(v, 2) - 0.05, 2) / 4e-4);
  return cache.emplace(visual_vertices, std::move(f)).first->second;
}

double percentile(std::vector<double> t, double q) {
  if (t.empty()) return 0.0;
  std::sort(t.begin(), t.end());
  return t[std::min(t.size() - 1, static_cast<size_t>(q * static_cast<double>(t.size())))];
}

double thread_cpu_seconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

template <class Frame>
void timed_frames(benchmark::State& state, const Fixture& f, Frame&& frame) {
  std::vector<double> times, cpu;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = thread_cpu_seconds();
    frame();
    cpu.push_back(thread_cpu_seconds() - c0);
    times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  state.counters["cpu_median_us"] = 1e6 * percentile(cpu, 0.5);
  state.counters["cpu_p99_us"] = 1e6 * percentile(cpu, 0.99);
  state.counters["visual_vertices"] = static_cast<double>(f.visual.vertices.rows());
  state.counters["physics_vertices"] = static_cast<double>(f.physics.vertices.rows());
  state.counters["median_us"] = 1e6 * percentile(times, 0.5);
  state.counters["p99_us"] = 1e6 * percentile(times, 0.99);
}

void BM_VisualMap(benchmark::State& state) {
  const Fixture& f = fixture(static_cast<int>(state.range(0)));
  Vertices positions(f.visual.vertices.rows(), 3), normals(f.visual.vertices.rows(), 3);
  Vertices* n = state.range(1) ? &normals : nullptr;
  timed_frames(state, f, [&] {
    organbem::map_visual_into(f.physics, f.mapping, f.u, positions, n);
    benchmark::DoNotOptimize(positions.data());
    benchmark::DoNotOptimize(normals.data());
  });
}

void BM_VisualMapFloat(benchmark::State& state) {
  const Fixture& f = fixture(static_cast<int>(state.range(0)));
  std::vector<float> positions(3 * f.visual.vertices.rows()), normals(state.range(1) ? positions.size() : 0);
  timed_frames(state, f, [&] {
    organbem::map_visual_into(f.physics, f.mapping, f.u, positions, normals);
    benchmark::DoNotOptimize(positions.data());
    benchmark::DoNotOptimize(normals.data());
  });
}

void BM_VisualMapAllocating(benchmark::State& state) {
  const Fixture& f = fixture(static_cast<int>(state.range(0)));
  timed_frames(state, f, [&] {
    Vertices p = organbem::map_visual(f.physics, f.mapping, f.u);
    benchmark::DoNotOptimize(p.data());
  });
}

BENCHMARK(BM_VisualMap)->ArgsProduct({{10000, 100000}, {0, 1}})->Unit(benchmark::kMillisecond)->Repetitions(5)
    ->ReportAggregatesOnly(true);
BENCHMARK(BM_VisualMapFloat)->ArgsProduct({{100000}, {0, 1}})->Unit(benchmark::kMillisecond)->Repetitions(5)
    ->ReportAggregatesOnly(true);
BENCHMARK(BM_VisualMapAllocating)->Arg(100000)->Unit(benchmark::kMillisecond)->Repetitions(5)
    ->ReportAggregatesOnly(true);

}  // namespace
