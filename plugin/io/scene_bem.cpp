/// @file Scene sections bem (the model's numerics: solver, basis, tolerance, surface precision, feature angle, threads,
/// quadrature) and cache.
#include <algorithm>
#include <iterator>
#include <string>
#include <thread>

#include "scene_reader.hpp"

namespace organbem::scene_io {

void read_bem(const Reader& r, const YAML::Node& node, Scene& scene) {
  ModelOptions& options = scene.spec.options;
  const Fields f = r.fields(node, "bem", {"feature_angle", "threads", "quadrature", "solver", "basis", "tolerance",
                                                   "basis_tolerance", "surface_precision"});
  // bem.solver and bem.basis: dense, compressed or auto; bem.surface_precision: double or single.
  const auto choice = [&](const char* key, const auto& table, auto& out, const char* expected) {
    if (!f.count(key)) return;
    const YAML::Node& value = f.at(key).value;
    const std::string name = value.IsScalar() ? value.Scalar() : std::string();
    const auto* it = std::find_if(std::begin(table), std::end(table), [&](const auto& s) { return name == s.first; });
    if (it == std::end(table))
      r.fail(value.Mark(), child_path("bem", key), std::string("expected ") + expected + ", got " + describe(value));
    out = it->second;
  };
  static const std::pair<const char*, BemSolver> kSolvers[] = {
      {"dense", BemSolver::dense}, {"compressed", BemSolver::compressed}, {"auto", BemSolver::automatic}};
  static const std::pair<const char*, BasisStorage> kBases[] = {
      {"dense", BasisStorage::dense}, {"compressed", BasisStorage::compressed}, {"auto", BasisStorage::automatic}};
  static const std::pair<const char*, SurfacePrecision> kPrecisions[] = {
      {"double", SurfacePrecision::double_precision}, {"single", SurfacePrecision::single_precision}};
  choice("solver", kSolvers, options.solver, "dense, compressed or auto");
  choice("basis", kBases, options.basis, "dense, compressed or auto");
  choice("surface_precision", kPrecisions, options.surface_precision, "double or single");
  if (f.count("tolerance")) options.tolerance = r.number(f.at("tolerance").value, "bem.tolerance");
  if (f.count("basis_tolerance"))
    options.basis_tolerance = r.number(f.at("basis_tolerance").value, "bem.basis_tolerance");
  if (f.count("feature_angle")) options.feature_angle_deg = r.number(f.at("feature_angle").value, "bem.feature_angle");
  if (f.count("threads")) options.threads = r.integer(f.at("threads").value, "bem.threads");
  if (f.count("quadrature")) {
    const YAML::Node& q = f.at("quadrature").value;
    const Fields g = r.fields(q, "bem.quadrature",
                              {"near_order", "far_order", "far_ratio", "subdivide_ratio", "max_depth", "singular_order",
                               "lump_ratio"});
    QuadratureOptions& o = options.quadrature;
    const auto get_int = [&](const char* name, int& out) {
      if (g.count(name)) out = r.integer(g.at(name).value, child_path("bem.quadrature", name));
    };
    const auto get_double = [&](const char* name, double& out) {
      if (g.count(name)) out = r.number(g.at(name).value, child_path("bem.quadrature", name));
    };
    get_int("near_order", o.near_order);
    get_int("far_order", o.far_order);
    get_double("far_ratio", o.far_ratio);
    get_double("subdivide_ratio", o.subdivide_ratio);
    get_int("max_depth", o.max_depth);
    get_int("singular_order", o.singular_order);
    if (g.count("lump_ratio")) o.lump_ratio = r.number(g.at("lump_ratio").value, "bem.quadrature.lump_ratio");
    r.validated(q, "bem.quadrature", "quadrature", [&] { validate_quadrature(o); });
  }
  r.validated(node, "bem", "bem", [&] { validate_model_options(options); });  // the ranges, as the library words them
  if (f.count("threads")) {
    // More threads than the hardware has only costs (100000 overflowed libgomp's stacks): capped, with a word.
    const int hardware = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    if (*options.threads > hardware) {
      scene.warnings.push_back(r.where(f.at("threads").value.Mark()) + ": bem.threads: " +
                               std::to_string(*options.threads) + " capped at the " + std::to_string(hardware) +
                               " hardware threads");
      options.threads = hardware;
    }
  }
}

void read_cache(const Reader& r, const YAML::Node& node, Scene& scene) {
  if (!node.IsScalar() || node.Scalar().empty()) {
    r.fail(node.Mark(), "cache", "expected true, false or a file path, got " + describe(node));
  }
  bool flag = false;
  if (node.Tag() != "!" && YAML::convert<bool>::decode(node, flag)) {
    if (flag) scene.cache_file = (r.dir() / (r.file().stem().string() + ".obemcache")).lexically_normal();
    return;
  }
  scene.cache_file = r.resolve(node.Scalar());
}

}  // namespace organbem::scene_io
