#pragma once
/// @file The files of a scene run (part of organbem::io, no Bullet): forces.csv, poses.csv, samples.csv,
/// haptics.csv, frames/*.vtp with frames.pvd, snapshot_T.png and summary.json, written from plain records.
///
/// A run makes one RunRecorder for its output folder, hands it one FrameRecord per output frame (and haptic answers
/// and snapshots as they come), and ends with finish(summary). The column layouts are those of scene_run.hpp.
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "organbem/result_io.hpp"
#include "organbem/run_summary.hpp"
#include "organbem/scene.hpp"
#include "organbem/surface_mesh.hpp"
#include "organbem/surface_png.hpp"
#include "organbem/visual_mapping.hpp"

namespace organbem {

/// What a recorder writes besides forces.csv, poses.csv and samples.csv.
struct RecorderOptions {
  std::vector<std::string> instruments;  ///< Instrument names, in the order of FrameRecord::tools.
  std::vector<int> sampled_vertices;     ///< Vertices whose displacement goes to samples.csv (each < #V).
  bool vtk = false;                      ///< Write frames/frame_NNNNN.vtp and frames.pvd.
  bool haptics = false;                  ///< Write haptics.csv.
  const SurfaceMesh* visual = nullptr;   ///< Visual surface (organ.visual), bound to the physics surface once (when
                                         ///< first shown); must outlive the recorder. Null: `mesh` is physics.
  OutputMesh mesh = OutputMesh::kBoth;   ///< What frames and snapshots show when there is a visual surface: physics
                                         ///< (frame_), visual (visual_, part 0) or both (frame_ part 0, visual_ part 1;
                                         ///< snapshot_T.png and snapshot_T_visual.png).
};

/// One instrument at an output frame.
struct ToolFrame {
  Eigen::Vector3d force = Eigen::Vector3d::Zero();   ///< Force the organ exerts on the tool (N).
  Eigen::Vector3d torque = Eigen::Vector3d::Zero();  ///< Its torque about the tool origin (N m).
  int contact_vertices = 0;                          ///< Vertices in contact with the tool.
  Eigen::Vector3d position = Eigen::Vector3d::Zero();            ///< Tool position as the organ saw it (m).
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();  ///< Tool orientation.
};

/// One output frame (the displacement is passed beside it, by reference).
struct FrameRecord {
  long step = 0;             ///< dt step index (the NNNNN of frame_NNNNN.vtp).
  double t = 0.0;            ///< Time (s).
  std::string state;         ///< Organ phase name ("rest", "deforming", "restoring").
  std::vector<ToolFrame> tools;  ///< One per instrument, in RecorderOptions::instruments order.
  Vertices traction;         ///< Per-vertex traction for the VTK frame (Pa, #V by 3); empty = zero.
  std::vector<char> contact; ///< Per-vertex contact flag for the VTK frame (#V); empty = none.
};

/// Writes the files of one scene run into a folder.
class RunRecorder {
 public:
  /// Creates out_dir, removes the files an earlier run left there (summary.json, the CSVs, frames.pvd, frames/,
  /// snapshot_*.png) and opens the CSVs with their headers. `mesh` (rest positions, m) must outlive the recorder.
  /// Throws std::filesystem::filesystem_error if out_dir cannot be created, Error if a file cannot be opened, or
  /// bind_visual's Error for a visual surface that cannot be bound.
  RunRecorder(const std::filesystem::path& out_dir, const SurfaceMesh& mesh, RecorderOptions options);

  /// True if frames get a VTK file (then FrameRecord::traction and contact are written).
  bool writes_vtk() const { return options_.vtk; }

  /// Appends one row per instrument to forces.csv and poses.csv, the sampled vertices to samples.csv and, with vtk,
  /// writes frames/frame_NNNNN.vtp (and visual_NNNNN.vtp) at the deformed positions. `displacement` is #V by 3 (m).
  /// Throws Error if a VTK file cannot be written.
  void frame(const FrameRecord& record, const Vertices& displacement);

  /// Appends `t,fx,fy,fz` to haptics.csv (s, N); ignored without RecorderOptions::haptics. Never throws.
  void haptic(double t, const Eigen::Vector3d& force);

  /// Writes snapshot_W.png (W = `when`, s, 3 decimals) of the surface displaced by `displacement` (m), titled with
  /// `now` (s) and max |u| (mm), the markers labelled: the physics surface, or the visual one (mapped) for visual,
  /// and both (the visual one as snapshot_W_visual.png) for both. Returns "" on success, else the warning "snapshot
  /// at t = W s skipped: WHY" (gnuplot missing or failing). Never throws.
  std::string snapshot(double when, double now, const Vertices& displacement, const std::vector<PictureMarker>& markers);

  /// Closes the CSVs, writes frames.pvd (with vtk) and summary.json. Throws Error if a file cannot be written.
  void finish(const SceneRunSummary& summary);
  /// The same without summary.json (an organ's folder of a several-organ run). Throws Error like finish.
  void close();

 private:
  std::filesystem::path out_dir_;            ///< The run's folder.
  const SurfaceMesh& mesh_;                  ///< Physics surface at rest (m).
  RecorderOptions options_;                  ///< What is written.
  /// The binding of options_.visual, made on first use (bind_visual's Error for a surface that cannot be bound).
  const VisualMapping& visual_map();
  /// The visual surface's displacement (m, #visual V by 3) for the physics one.
  Vertices visual_displacement(const Vertices& displacement);

  std::optional<VisualMapping> visual_map_;  ///< Binding of options_.visual (when shown).
  std::ofstream forces_, poses_, samples_, haptics_;  ///< The open CSV traces.
  std::vector<PvdDataSet> pvd_;              ///< The frames written so far, for frames.pvd.
};

}  // namespace organbem
