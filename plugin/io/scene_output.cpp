/// @file Scene section output: frame interval, VTK frames, PNG snapshot times and the surface they show.
#include "scene_reader.hpp"

namespace organbem::scene_io {

void read_output(const Reader& r, const YAML::Node& node, Scene& scene) {
  const Fields f = r.fields(node, "output", {"every", "vtk", "snapshots", "mesh"});
  OutputSpec& out = scene.output;
  if (f.count("every")) {
    const YAML::Node& n = f.at("every").value;
    out.every = r.integer(n, "output.every");
    if (out.every < 1) r.fail(n.Mark(), "output.every", "must be >= 1 step, got " + describe(n));
  }
  if (f.count("vtk")) out.vtk = r.boolean(f.at("vtk").value, "output.vtk");
  if (f.count("snapshots")) {
    const YAML::Node& s = f.at("snapshots").value;
    if (!s.IsSequence()) r.fail(s.Mark(), "output.snapshots", "expected a list of times (s), got " + describe(s));
    for (std::size_t i = 0; i < s.size(); ++i) {
      const std::string sp = index_path("output.snapshots", i);
      const double t = r.number(s[i], sp);
      if (t < 0.0) r.fail(s[i].Mark(), sp, "must be >= 0 s, got " + describe(s[i]));
      if (!out.snapshots.empty() && !(t > out.snapshots.back())) {
        r.fail(s[i].Mark(), sp, "times must be increasing");
      }
      out.snapshots.push_back(t);
    }
  }
  if (f.count("mesh")) {
    const YAML::Node& m = f.at("mesh").value;
    const std::string name = m.IsScalar() ? m.Scalar() : std::string();
    if (name == "physics") {
      out.mesh = OutputMesh::kPhysics;
    } else if (name == "visual" || name == "both") {
      out.mesh = name == "visual" ? OutputMesh::kVisual : OutputMesh::kBoth;
      for (const SceneOrgan* o : scene_organs(scene)) {
        if (o->visual) continue;
        const std::string organ = o->name.empty() ? "the organ" : "organ '" + o->name + "'";
        r.fail(m.Mark(), "output.mesh",
               "'" + name + "' needs a visual mesh, and " + organ +
                   " has none (give it `visual: FILE` or `mesh: {file, remesh}`, or write physics)");
      }
    } else {
      r.fail(m.Mark(), "output.mesh", "expected physics, visual or both, got " + describe(m));
    }
  }
}

}  // namespace organbem::scene_io
