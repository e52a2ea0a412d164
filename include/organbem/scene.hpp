#pragma once
/// @file Scene files (YAML): organ (or organs), static load cases and numerics, parsed into OrganModelSpecs.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "organbem/contact_solve.hpp"
#include "organbem/instrument_script.hpp"
#include "organbem/organ_model.hpp"
#include "organbem/region.hpp"
#include "organbem/restoring.hpp"
#include "organbem/tool_shape.hpp"

namespace organbem {

/// How an instrument moves.
enum class InstrumentMotion {
  kKinematic,  ///< Follows its script exactly; reports the force it feels.
  kDynamic,    ///< A rigid body of `mass` that receives the force; its script gives the start pose and hand forces.
};

/// One instrument of a scene (`instruments:` list).
struct InstrumentSpec {
  std::string name;                                      ///< Unique name (forces.csv, summary.json).
  ToolShape shape = ToolShape::sphere(0.005);            ///< Shape in the tool frame.
  InstrumentMotion motion = InstrumentMotion::kKinematic;  ///< kinematic or {dynamic: {mass}}.
  double mass = 0.0;                                     ///< kg (dynamic only).
  Eigen::Vector3d linear_factor = Eigen::Vector3d::Ones();   ///< Dynamic: Bullet's linear factor per world axis (0 locks
                                                             ///< it: a probe guided along z is [0, 0, 1]).
  Eigen::Vector3d angular_factor = Eigen::Vector3d::Ones();  ///< Dynamic: Bullet's angular factor (0 = no rotation).
  InstrumentContact contact = InstrumentContact::kFrictionless;  ///< frictionless, stick, grasp or coulomb.
  double mu = 0.0;  ///< contact: {coulomb: {mu: ...}}: the friction coefficient (-, finite, >= 0).
  bool between_vertices = false;  ///< `between_vertices: true`: face contacts (BulletOrgan::set_between_vertices);
                                  ///< frictionless and grasp instruments only.
  std::optional<Region> jaws;                            ///< grasp: what the jaws hold, in the tool frame (m); empty =
                                                         ///< the vertices within the grasp margin of the tool.
  InstrumentScript script;                               ///< Keyframes (poses and events).
  std::string location;                                  ///< "FILE:LINE:COLUMN" of the instrument (for errors).
  std::string motion_location;                           ///< "FILE:LINE:COLUMN" of its `motion` value.
};

/// `simulation:` settings.
struct SimulationSpec {
  double dt = 0.001;        ///< Output step (s); each is split into `substeps` organ steps.
  int substeps = 1;         ///< Organ steps per dt (>= 1).
  double duration = 0.0;    ///< Simulated time (s); 0 in the file = last script key + 1 s.
  Eigen::Vector3d gravity = Eigen::Vector3d(0.0, 0.0, -9.81);  ///< m/s^2 (used by dynamic instruments only).
  double surface_interval = 0.0;  ///< Full-surface update period (s, >= 0; OrganStateOptions::surface_interval):
                                  ///< 0 = every organ step; output frames always see the whole surface.
};

/// Which surface the VTK frames and PNG snapshots show (`output.mesh`).
enum class OutputMesh {
  kPhysics,  ///< The physics (BEM) surface: frames/frame_NNNNN.vtp, snapshot_T.png.
  kVisual,   ///< The visual surface mapped onto it: frames/visual_NNNNN.vtp, snapshot_T.png of the visual surface.
  kBoth,     ///< Both: frame_ (part 0) and visual_ (part 1) frames, snapshot_T.png (physics) and
             ///< snapshot_T_visual.png.
};

/// `output:` settings.
struct OutputSpec {
  int every = 10;                  ///< Write a frame (VTK, forces.csv rows) every this many dt steps (>= 1).
  bool vtk = true;                 ///< Write frames/frame_NNNNN.vtp and the .pvd index.
  std::vector<double> snapshots;   ///< Times (s) of PNG snapshots, increasing, within [0, duration].
  std::optional<OutputMesh> mesh;  ///< `output.mesh: physics | visual | both`; empty = per organ: both when it has a
                                   ///< visual mesh, else physics (output_mesh()).
};

/// `haptics:` settings: a haptic device polling one instrument's force between world steps.
struct HapticsSpec {
  int instrument = -1;     ///< Index into Scene::instruments (by name in the file).
  double rate_hz = 1000;   ///< Query rate (Hz, > 0; at most 1e8 queries in the whole run).
};

/// One `variants:` entry: the same scene with another material (e.g. two shear moduli).
struct SceneVariant {
  std::string name;    ///< Output subfolder name.
  Material material;   ///< The organ material of this variant.
};

/// One organ of a scene: the `organ:` section, or one entry of the `organs:` list.
struct SceneOrgan {
  std::string name;                      ///< `organs[i].name` (output subfolder DIR/NAME, summary key); empty for the
                                         ///< one-organ `organ:` form.
  OrganModelSpec spec;                   ///< Mesh, material, boundary conditions, load cases, loadable set, numerics.
  std::string mesh_source;               ///< "generate: KIND" or the mesh file path.
  std::optional<SurfaceMesh> visual;     ///< `visual: FILE` (scaled by mesh_scale): the rendered surface, bound
                                         ///< to the physics mesh (visual_mapping.hpp); empty = render the physics mesh.
  std::filesystem::path cache_file;      ///< Basis cache file, empty when caching is off.
  std::optional<RestoringOptions> restoring;  ///< `restoring:`; empty = default_restoring(model).
};

/// A parsed scene: static (organ, loads) and, optionally, instruments with their scripts. With `organ:` the scene is
/// its one organ (the SceneOrgan part, name empty); with `organs:` the organs are in `organs` and the SceneOrgan
/// part is unused (scene_organs() gives either).
struct Scene : SceneOrgan {
  std::filesystem::path file;            ///< Scene file (relative paths resolve against its folder).
  std::vector<std::string> warnings;     ///< Repairs done while loading (e.g. flipped normals).
  std::vector<SceneOrgan> organs;        ///< `organs:`: every organ, in file order, each named; empty for `organ:`.

  std::vector<InstrumentSpec> instruments;  ///< Scripted instruments; empty for a static scene.
  SimulationSpec simulation;                ///< `simulation:` (defaults when absent).
  OutputSpec output;                        ///< `output:` (defaults when absent).
  std::vector<SceneVariant> variants;       ///< `variants:`; empty = the scene runs as written.
  std::optional<HapticsSpec> haptics;       ///< `haptics: {instrument: NAME, rate_hz: R}`; empty = none.
  std::string variant;                      ///< Name of the variant this scene is (scene_variant), else empty.
};

/// The organs of a scene: those of `organs:`, or the scene itself for the one-organ form (pointers into `scene`).
/// Never throws (but bad_alloc).
std::vector<const SceneOrgan*> scene_organs(const Scene& scene);

/// The surface the outputs of `organ` show: output.mesh when given, else both when the organ has a visual mesh, else
/// physics. Never throws.
OutputMesh output_mesh(const OutputSpec& output, const SceneOrgan& organ);

/// The scene with variant i's material (cache file suffixed by its name, no variants left); throws Error for a bad i.
Scene scene_variant(const Scene& scene, std::size_t i);

/// Reads and validates a scene file; throws Error "FILE:LINE:COLUMN: FIELD: what is wrong".
Scene load_scene(const std::filesystem::path& file);

/// Parses scene text as if read from `file` (used for errors and relative paths); throws like load_scene.
Scene parse_scene(const std::string& text, const std::filesystem::path& file);

}  // namespace organbem
