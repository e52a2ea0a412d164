/// @file Scene section instruments: name, shape, motion (kinematic or dynamic), contact, jaws and keyframe script.
#include "scene_reader.hpp"

namespace organbem::scene_io {
namespace {

ToolShape read_shape(const Reader& r, const YAML::Node& node, const std::string& path) {
  constexpr const char* kShapes = "sphere, capsule, cylinder, box, hull";
  if (!node.IsMap()) {
    r.fail(node.Mark(), path, std::string("expected a shape (a mapping with one of ") + kShapes + "), got " +
                                describe(node));
  }
  if (node.size() != 1) {
    r.fail(node.Mark(), path, std::string("a shape needs exactly one of ") + kShapes + " (got " +
                                std::to_string(node.size()) + ")");
  }
  const YAML::Node key = node.begin()->first;
  const YAML::Node value = node.begin()->second;
  if (!key.IsScalar()) r.fail(key.Mark(), path, "a key must be a plain name, got " + describe(key));
  const std::string kind = key.Scalar();
  const std::string sub = child_path(path, kind);
  // The ranges are the ToolShape factories' (lengths > 0 m, a capsule's length >= 0 m), reported at the value.
  std::optional<ToolShape> shape;
  if (kind == "sphere") {
    const Fields f = r.fields(value, sub, {"radius"});
    const double radius = r.number(r.require(f, "radius", value, sub).value, child_path(sub, "radius"));
    r.validated(value, sub, sub, [&] { shape = ToolShape::sphere(radius, path); });
    return *shape;
  }
  if (kind == "capsule" || kind == "cylinder") {
    const Fields f = r.fields(value, sub, {"radius", "length"});
    const double radius = r.number(r.require(f, "radius", value, sub).value, child_path(sub, "radius"));
    const double length = r.number(r.require(f, "length", value, sub).value, child_path(sub, "length"));
    r.validated(value, sub, sub, [&] {
      shape = kind == "capsule" ? ToolShape::capsule(radius, length, path) : ToolShape::cylinder(radius, length, path);
    });
    return *shape;
  }
  if (kind == "box") {
    const Fields f = r.fields(value, sub, {"size"});
    const Eigen::Vector3d size = r.vec3(r.require(f, "size", value, sub).value, child_path(sub, "size"));
    r.validated(value, sub, sub, [&] { shape = ToolShape::box(size, path); });
    return *shape;
  }
  if (kind == "hull") {
    const Fields f = r.fields(value, sub, {"points"});
    const YAML::Node& pts = r.require(f, "points", value, sub).value;
    const std::string pp = child_path(sub, "points");
    if (!pts.IsSequence()) r.fail(pts.Mark(), pp, "expected a list of points [x, y, z], got " + describe(pts));
    std::vector<Eigen::Vector3d> points;
    for (std::size_t i = 0; i < pts.size(); ++i) points.push_back(r.vec3(pts[i], index_path(pp, i)));
    try {
      return ToolShape::convex_hull(points, path);  // at least 4 points, not all in one plane
    } catch (const Error& e) {
      const std::string what = e.what();
      if (what.rfind(pp, 0) == 0) r.fail(pts.Mark(), "", what);
      r.fail(pts.Mark(), pp, what);
    }
  }
  r.fail(key.Mark(), sub, std::string("unknown shape (expected one of: ") + kShapes + ")");
}

InstrumentScript read_script(const Reader& r, const YAML::Node& node, const std::string& path) {
  if (!node.IsSequence() || node.size() == 0) {
    r.fail(node.Mark(), path, "expected a non-empty list of keys {t, position, orientation, event}, got " +
                                (node.IsSequence() ? std::string("an empty list") : describe(node)));
  }
  std::vector<ScriptKey> keys;
  for (std::size_t i = 0; i < node.size(); ++i) {
    const YAML::Node item = node[i];
    const std::string ip = index_path(path, i);
    const Fields f = r.fields(item, ip, {"t", "position", "orientation", "event", "force"});
    ScriptKey key;
    const YAML::Node& t = r.require(f, "t", item, ip).value;
    key.t = r.number(t, child_path(ip, "t"));
    if (key.t < 0.0) r.fail(t.Mark(), child_path(ip, "t"), "must be >= 0 s, got " + describe(t));
    if (f.count("position")) key.position = r.vec3(f.at("position").value, child_path(ip, "position"));
    if (f.count("force")) key.force = r.vec3(f.at("force").value, child_path(ip, "force"));
    if (f.count("orientation")) {
      const YAML::Node& q = f.at("orientation").value;
      const std::string qp = child_path(ip, "orientation");
      if (!q.IsSequence() || q.size() != 4) {
        r.fail(q.Mark(), qp, "expected a quaternion [w, x, y, z], got " +
                               (q.IsSequence() ? "a list of " + std::to_string(q.size()) : describe(q)));
      }
      double c[4];
      for (std::size_t j = 0; j < 4; ++j) c[j] = r.number(q[j], index_path(qp, j));
      key.orientation = Eigen::Quaterniond(c[0], c[1], c[2], c[3]);
    }
    if (f.count("event")) {
      const YAML::Node& e = f.at("event").value;
      const std::string name = r.string_value(e, child_path(ip, "event"));
      if (name == "grasp") {
        key.event = ScriptEventKind::kGrasp;
      } else if (name == "release") {
        key.event = ScriptEventKind::kRelease;
      } else {
        r.fail(e.Mark(), child_path(ip, "event"), "unknown event '" + name + "' (expected grasp or release)");
      }
    }
    if (!key.position && !key.orientation && !key.event && !key.force) {
      r.fail(item.Mark(), ip, "a key needs a position, an orientation, an event or a force");
    }
    keys.push_back(key);
  }
  // Increasing times, non-zero quaternions and a position somewhere are InstrumentScript's rules.
  std::optional<InstrumentScript> script;
  r.validated(node, path, path, [&] { script = InstrumentScript(std::move(keys), path); });
  return *script;
}

/// What a script may hold depends on the instrument: forces drive dynamic ones, poses move kinematic ones, and
/// grasp / release events need a grasp instrument.
void check_script_use(const Reader& r, const InstrumentSpec& inst, const YAML::Node& node, const std::string& path) {
  const auto& keys = inst.script.keys();
  for (std::size_t i = 0; i < keys.size(); ++i) {
    const YAML::Node item = node[i];
    const std::string ip = index_path(path, i);
    if (keys[i].event && inst.contact != InstrumentContact::kGrasp) {
      r.fail(item["event"].Mark(), child_path(ip, "event"),
           std::string(script_event_name(*keys[i].event)) + " events need `contact: grasp` (this instrument's is " +
               instrument_contact_name(inst.contact) + ")");
    }
    if (inst.motion == InstrumentMotion::kKinematic && keys[i].force) {
      r.fail(item["force"].Mark(), child_path(ip, "force"),
           "forces drive dynamic instruments; a kinematic one follows its poses (use motion: {dynamic: {mass: KG}})");
    }
    if (inst.motion == InstrumentMotion::kDynamic && i > 0 && (keys[i].position || keys[i].orientation)) {
      const char* what = keys[i].position ? "position" : "orientation";
      r.fail(item[what].Mark(), child_path(ip, what),
           "a dynamic instrument moves under gravity, the organ and its `force` keys: only the first key may give "
           "a pose (its start)");
    }
  }
}

}  // namespace

void read_instruments(const Reader& r, const YAML::Node& node, Scene& scene) {
  if (!node.IsSequence() || node.size() == 0) {
    r.fail(node.Mark(), "instruments",
         "expected a non-empty list of instruments ({name, shape, motion, contact, script}), got " +
             (node.IsSequence() ? std::string("an empty list") : describe(node)));
  }
  std::map<std::string, std::size_t> names;
  for (std::size_t i = 0; i < node.size(); ++i) {
    const YAML::Node item = node[i];
    const std::string path = index_path("instruments", i);
    const Fields f = r.fields(item, path, {"name", "shape", "motion", "contact", "jaws", "between_vertices", "script"});
    InstrumentSpec inst;
    inst.location = r.where(item.Mark());
    inst.name = unique_name(r, f, item, path, "instruments", "instrument", i, names);
    inst.shape = read_shape(r, r.require(f, "shape", item, path).value, child_path(path, "shape"));
    if (f.count("motion")) {
      const YAML::Node& m = f.at("motion").value;
      const std::string mp = child_path(path, "motion");
      inst.motion_location = r.where(m.Mark());
      if (m.IsScalar() && m.Scalar() == "kinematic") {
        inst.motion = InstrumentMotion::kKinematic;
      } else if (m.IsMap()) {
        const Fields g = r.fields(m, mp, {"dynamic"});
        const YAML::Node& d = r.require(g, "dynamic", m, mp).value;
        const Fields h = r.fields(d, child_path(mp, "dynamic"), {"mass", "linear_factor", "angular_factor"});
        inst.motion = InstrumentMotion::kDynamic;
        inst.mass = r.positive(r.require(h, "mass", d, child_path(mp, "dynamic")).value,
                             child_path(mp, "dynamic.mass"), " kg");
        for (const char* key : {"linear_factor", "angular_factor"}) {
          if (!h.count(key)) continue;
          const YAML::Node& n = h.at(key).value;
          const std::string kp = child_path(mp, std::string("dynamic.") + key);
          const Eigen::Vector3d v = r.vec3(n, kp);
          if ((v.array() < 0.0).any() || (v.array() > 1.0).any()) {
            r.fail(n.Mark(), kp, "each entry must be in [0, 1] (0 locks the axis, 1 frees it)");
          }
          (std::string(key) == "linear_factor" ? inst.linear_factor : inst.angular_factor) = v;
        }
      } else {
        r.fail(m.Mark(), mp, "expected `kinematic` or `{dynamic: {mass: KG}}`, got " + describe(m));
      }
    } else {
      inst.motion_location = r.where(item.Mark());
    }
    if (f.count("contact")) {
      const YAML::Node& c = f.at("contact").value;
      const std::string cp = child_path(path, "contact");
      const std::string kind = c.IsScalar() ? c.Scalar() : std::string();
      if (kind == "frictionless") {
        inst.contact = InstrumentContact::kFrictionless;
      } else if (kind == "stick") {
        inst.contact = InstrumentContact::kStick;
      } else if (kind == "grasp") {
        inst.contact = InstrumentContact::kGrasp;
      } else if (c.IsMap() && c.size() == 1 && c["coulomb"]) {
        const std::string fp = cp + ".coulomb";
        const Fields cf = r.fields(c["coulomb"], fp, {"mu"});
        const YAML::Node& m = r.require(cf, "mu", c["coulomb"], fp).value;
        inst.contact = InstrumentContact::kCoulomb;
        inst.mu = r.number(m, fp + ".mu");
        r.validated_value(m, fp + ".mu", [&] { validate_friction_coefficient(inst.mu, fp + ".mu"); });
      } else {
        r.fail(c.Mark(), cp, "expected frictionless, stick, grasp or {coulomb: {mu: MU}}, got " + describe(c));
      }
    }
    if (f.count("between_vertices")) {
      const YAML::Node& b = f.at("between_vertices").value;
      const std::string bp = child_path(path, "between_vertices");
      inst.between_vertices = r.boolean(b, bp);
      try {
        if (inst.between_vertices) validate_between_vertices(inst.contact, bp, "this one's");
      } catch (const RangeError& e) {
        r.fail(b.Mark(), bp, e.rule());  // the rule, not the value (true)
      }
    }
    if (f.count("jaws")) {
      const YAML::Node& j = f.at("jaws").value;
      const std::string jp = child_path(path, "jaws");
      if (inst.contact != InstrumentContact::kGrasp) {
        r.fail(j.Mark(), jp, "jaws are for grasp instruments (this one's contact is " +
                               std::string(instrument_contact_name(inst.contact)) + ")");
      }
      if (has_vertex_list(j)) {
        r.fail(j.Mark(), jp, "the jaws are a region in the tool frame: box, sphere, half_space or not (no vertex list)");
      }
      inst.jaws = read_region(r, j, jp, scene.spec.mesh);
    }
    const YAML::Node& script = r.require(f, "script", item, path).value;
    inst.script = read_script(r, script, child_path(path, "script"));
    check_script_use(r, inst, script, child_path(path, "script"));
    scene.instruments.push_back(std::move(inst));
  }
}

}  // namespace organbem::scene_io
