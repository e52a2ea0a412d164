// prepare_mesh on a large input (issue 12 section 1: 500k triangles in, 3000 vertices out in <= 30 s):
//   ./build/tests/bench/organbem_bench --benchmark_filter=PrepareMesh
// The icosphere (frequency 160: 256002 vertices, 512000 triangles, radius 5 cm) is generated once, outside the
// timed loop; one iteration (a run takes seconds). Counters: the result's size and quality.
#include <cmath>

#include <benchmark/benchmark.h>

#include "organbem/mesh_generate.hpp"
#include "organbem/mesh_prepare.hpp"

namespace {

const organbem::SurfaceMesh& big_sphere() {
  static const organbem::SurfaceMesh mesh = [] {
    organbem::MeshRecipe r;
    r.kind = "icosphere";
    r.params["radius"] = {0.05};
    r.params["frequency"] = {160};
    return organbem::generate_mesh(r);
  }();
  return mesh;
}

void BM_PrepareMesh500kTo3000(benchmark::State& state) {
  const organbem::SurfaceMesh& in = big_sphere();
  organbem::PrepareOptions o;
  o.target_vertices = 3000;
  organbem::PrepareReport r;
  for (auto _ : state) {
    organbem::PreparedMesh p = organbem::prepare_mesh(in, o);
    benchmark::DoNotOptimize(p.mesh.vertices.data());
    r = p.report;
  }
  state.counters["triangles_in"] = r.input.triangles;
  state.counters["vertices_out"] = r.output.vertices;
  state.counters["repair_s"] = r.repair_seconds;
  state.counters["decimate_s"] = r.decimate_seconds;
  state.counters["remesh_s"] = r.remesh_seconds;
  state.counters["measure_s"] = r.measure_seconds;
  state.counters["hausdorff_m"] = r.hausdorff;
  state.counters["hausdorff_bound_m"] = r.hausdorff_bound.value_or(0.0);
  state.counters["volume_change_pct"] = 100.0 * (r.output.volume - r.repaired.volume) / r.repaired.volume;
  state.counters["min_angle_deg"] = r.output.min_angle_deg;
  state.counters["worst_aspect"] = r.output.worst_aspect_ratio;
}
BENCHMARK(BM_PrepareMesh500kTo3000)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

}  // namespace
