#pragma once
// The small model both cache fuzz targets load against: a 1 x 1 x 1-division box (8 vertices), bottom fixed, a
// push on the top, every free vertex loadable. Built once per process; its cache file is the valid seed.
#include <cstdint>
#include <fstream>
#include <iterator>
#include <memory>
#include <string>

#include "fuzz_common.hpp"
#include "organbem/mesh_generate.hpp"
#include "organbem/organ_model.hpp"

namespace organbem_fuzz {

inline organbem::OrganModelSpec cache_spec() {
  organbem::OrganModelSpec spec;
  spec.mesh = organbem::generate_mesh({"box", {{"size", {0.1, 0.1, 0.05}}, {"divisions", {1, 1, 1}}}});
  const auto& v = spec.mesh.vertices;
  const auto& f = spec.mesh.triangles;
  const double z_top = v.col(2).maxCoeff();
  spec.bc.fixed.assign(v.rows(), 0);
  for (int i = 0; i < v.rows(); ++i) spec.bc.fixed[i] = v(i, 2) < 1e-9;
  organbem::SurfaceLoad load{"push"};
  load.traction.setZero(f.rows(), 3);
  for (int t = 0; t < f.rows(); ++t)
    if ((v(f.row(t), 2).array() > z_top - 1e-9).all()) load.traction.row(t) << 0.0, 0.0, -100.0;
  spec.loads.push_back(load);
  spec.options.threads = 1;
  return spec;
}

struct CacheFixture {
  organbem::OrganModelSpec spec = cache_spec();
  std::string valid;  ///< Bytes of a valid cache file for spec.
  CacheFixture() {
    const auto model = organbem::build_organ_model(spec);
    const auto file = scratch_dir() / "valid.obemcache";
    organbem::save_organ_model(*model, file);
    std::ifstream in(file, std::ios::binary);
    valid.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    if (valid.size() < 76) std::abort();
  }
};

inline const CacheFixture& cache_fixture() {
  static const CacheFixture f;
  return f;
}

/// What a loaded model is used for: both solve paths (the direct one runs dgetrs with the cached pivots).
inline void use_model(const organbem::OrganModel& model) {
  (void)organbem::solve_static_direct(model, model.spec.loads.front());
  (void)organbem::solve_static_by_basis(model, model.spec.loads.front());
}

/// Writes the valid seed to $ORGANBEM_FUZZ_WRITE_SEED (payload = false: the whole file; true: the body after the
/// 36-byte header, without the checksum), used by .ci/fuzz.sh to make the seed corpus.
inline void maybe_write_seed(bool payload) {
  const char* out = std::getenv("ORGANBEM_FUZZ_WRITE_SEED");
  if (!out) return;
  const std::string& v = cache_fixture().valid;
  const std::string bytes = payload ? v.substr(36, v.size() - 36 - 8) : v;
  std::ofstream(out, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

}  // namespace organbem_fuzz
