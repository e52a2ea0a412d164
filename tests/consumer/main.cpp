// Smallest complete use of an installed OrganBEM: a box fixed at its bottom, pushed down on its top.
#include <cmath>
#include <cstdio>
#include <exception>

#include <organbem/mesh_generate.hpp>
#include <organbem/organ_model.hpp>

int main() {
  try {
    organbem::OrganModelSpec spec;
    spec.mesh = organbem::generate_mesh({"box", {{"divisions", {2, 2, 2}}}});
    const auto& v = spec.mesh.vertices;
    const auto& f = spec.mesh.triangles;
    const double z_top = v.col(2).maxCoeff();

    spec.bc.fixed.assign(v.rows(), 0);  // fix the bottom face z = 0
    for (int i = 0; i < v.rows(); ++i) spec.bc.fixed[i] = v(i, 2) < 1e-9;

    organbem::SurfaceLoad load{"push"};  // 100 Pa downwards on the top face
    load.traction.setZero(f.rows(), 3);
    for (int t = 0; t < f.rows(); ++t)
      if ((v(f.row(t), 2).array() > z_top - 1e-9).all()) load.traction.row(t) << 0.0, 0.0, -100.0;
    spec.loads.push_back(load);

    const auto model = organbem::build_organ_model(spec);
    const organbem::StaticSolution s = organbem::solve_static_direct(*model, model->spec.loads.front());

    const double max_u = s.displacement.rowwise().norm().maxCoeff();
    const double residual = s.residual().norm();
    std::printf("vertices %d, triangles %d, unknowns %d\n", int(v.rows()), int(f.rows()), model->layout.size());
    std::printf("max |u| = %.6g m\n", max_u);
    std::printf("equilibrium residual = %.3g N (applied %.3g N)\n", residual, s.applied_force.norm());
    if (!std::isfinite(max_u) || !std::isfinite(residual) || !(max_u > 0.0)) {
      std::fprintf(stderr, "consumer: the solution is not finite or zero\n");
      return 1;
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "consumer: %s\n", e.what());
    return 1;
  }
}
