/// @file The files of a scene run: CSV traces, VTK frames with their collection, PNG snapshots, summary.json.
#include "organbem/run_recorder.hpp"

#include <algorithm>
#include <cstdio>
#include <system_error>
#include <utility>

#include "organbem/detail/output_file.hpp"
#include "organbem/error.hpp"

namespace organbem {
namespace fs = std::filesystem;
namespace {

std::string fixed3(double value) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.3f", value);
  return buffer;
}

/// Opens `name` in `dir` with its header line and the stream precision of its numbers (significant digits).
std::ofstream open_csv(const fs::path& dir, const char* name, const char* header, int precision) {
  std::ofstream out = open_output(dir / name);
  out << header << '\n';
  out.precision(precision);
  return out;
}

}  // namespace

RunRecorder::RunRecorder(const fs::path& out_dir, const SurfaceMesh& mesh, RecorderOptions options)
    : out_dir_(out_dir), mesh_(mesh), options_(std::move(options)) {
  fs::create_directories(out_dir_);
  // An output folder used before: clear what this run writes, so that no stale frame, snapshot or summary of an
  // earlier run stays beside this one's files (a failed run then leaves no old summary.json either).
  {
    std::error_code ec;
    for (const char* name : {"summary.json", "forces.csv", "poses.csv", "samples.csv", "haptics.csv", "frames.pvd"})
      fs::remove(out_dir_ / name, ec);
    fs::remove_all(out_dir_ / "frames", ec);
    for (const auto& e : fs::directory_iterator(out_dir_, ec)) {
      const std::string n = e.path().filename().string();
      if (n.rfind("snapshot_", 0) == 0 && e.path().extension() == ".png") fs::remove(e.path(), ec);
    }
  }
  forces_ = open_csv(out_dir_, "forces.csv", "t,instrument,fx,fy,fz,tx,ty,tz,contact_vertices,state,max_displacement", 10);
  poses_ = open_csv(out_dir_, "poses.csv", "t,instrument,x,y,z,qw,qx,qy,qz", 12);
  samples_ = open_csv(out_dir_, "samples.csv", "t,vertex,ux,uy,uz", 10);
  if (options_.vtk) fs::create_directories(out_dir_ / "frames");
  if (!options_.visual) options_.mesh = OutputMesh::kPhysics;
  // organ.visual: the rendered surface follows the physics one (bound once, written beside each frame).
  if (options_.vtk && options_.mesh != OutputMesh::kPhysics) visual_map();
  if (options_.haptics) haptics_ = open_csv(out_dir_, "haptics.csv", "t,fx,fy,fz", 10);
}

void RunRecorder::frame(const FrameRecord& record, const Vertices& displacement) {
  const double t = record.t;
  const double max_u = max_displacement(displacement);
  const std::size_t tools = std::min(record.tools.size(), options_.instruments.size());
  for (std::size_t i = 0; i < tools; ++i) {
    const ToolFrame& tool = record.tools[i];
    const std::string& name = options_.instruments[i];
    const Eigen::Vector3d& f = tool.force;
    const Eigen::Vector3d& m = tool.torque;
    forces_ << t << ',' << name << ',' << f.x() << ',' << f.y() << ',' << f.z() << ',' << m.x() << ',' << m.y() << ','
            << m.z() << ',' << tool.contact_vertices << ',' << record.state << ',' << max_u << '\n';
    const Eigen::Vector3d& x = tool.position;
    const Eigen::Quaterniond& q = tool.orientation;
    poses_ << t << ',' << name << ',' << x.x() << ',' << x.y() << ',' << x.z() << ',' << q.w() << ',' << q.x() << ','
           << q.y() << ',' << q.z() << '\n';
  }
  for (const int v : options_.sampled_vertices) {
    samples_ << t << ',' << v << ',' << displacement(v, 0) << ',' << displacement(v, 1) << ',' << displacement(v, 2)
             << '\n';
  }
  if (!options_.vtk) return;
  char name[64];
  int part = 0;
  if (options_.mesh != OutputMesh::kVisual) {
    std::snprintf(name, sizeof(name), "frames/frame_%05ld.vtp", record.step);
    write_frame_vtp(out_dir_ / name, mesh_, displacement, record.traction, record.contact);
    pvd_.push_back({t, part++, name});
  }
  if (options_.mesh != OutputMesh::kPhysics) {  // the visual surface's displacement; no contact fields
    std::snprintf(name, sizeof(name), "frames/visual_%05ld.vtp", record.step);
    write_frame_vtp(out_dir_ / name, *options_.visual, visual_displacement(displacement), Vertices(), {});
    pvd_.push_back({t, part, name});
  }
}

const VisualMapping& RunRecorder::visual_map() {
  if (!visual_map_) visual_map_ = bind_visual(mesh_, options_.visual->vertices);
  return *visual_map_;
}

Vertices RunRecorder::visual_displacement(const Vertices& displacement) {
  return map_visual(mesh_, visual_map(), displacement) - options_.visual->vertices;
}

void RunRecorder::haptic(double t, const Eigen::Vector3d& force) {
  if (!options_.haptics) return;
  haptics_ << t << ',' << force.x() << ',' << force.y() << ',' << force.z() << '\n';
}

std::string RunRecorder::snapshot(double when, double now, const Vertices& displacement,
                                  const std::vector<PictureMarker>& markers) {
  const std::string title =
      "t = " + fixed3(now) + " s, max |u| = " + fixed3(1000.0 * max_displacement(displacement)) + " mm";
  const std::string stem = "snapshot_" + fixed3(when);
  std::string why;
  if (options_.mesh != OutputMesh::kVisual)
    why = write_surface_png(out_dir_ / (stem + ".png"), mesh_, displacement, title, markers);
  if (why.empty() && options_.mesh != OutputMesh::kPhysics) {
    Vertices shown;
    try {
      shown = visual_displacement(displacement);
    } catch (const Error& e) {
      why = e.what();
    }
    const std::string name = stem + (options_.mesh == OutputMesh::kBoth ? "_visual.png" : ".png");
    if (why.empty()) why = write_surface_png(out_dir_ / name, *options_.visual, shown, title, markers);
  }
  return why.empty() ? std::string() : "snapshot at t = " + fixed3(when) + " s skipped: " + why;
}

void RunRecorder::close() {
  finish_output(forces_, out_dir_ / "forces.csv");
  finish_output(poses_, out_dir_ / "poses.csv");
  finish_output(samples_, out_dir_ / "samples.csv");
  if (options_.haptics) finish_output(haptics_, out_dir_ / "haptics.csv");
  if (options_.vtk) write_pvd(out_dir_ / "frames.pvd", pvd_);
}

void RunRecorder::finish(const SceneRunSummary& summary) {
  close();
  write_run_summary_json(out_dir_ / "summary.json", summary);
}

}  // namespace organbem
