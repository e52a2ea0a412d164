#pragma once
/// @file A PNG picture of a deformed organ surface: shaded triangles coloured by |u| (mm colour bar), the instruments
/// marked, the camera looking at the contact region (gnuplot's pm3d, spawned without a shell, subprocess.hpp).
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "organbem/surface_mesh.hpp"

namespace organbem {

/// A point drawn on the picture (an instrument's centre) with its name.
struct PictureMarker {
  std::string name;                                ///< Label (the instrument's name).
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< World position (m).
};

/// gnuplot `set view ROT_X, ROT_Z` (degrees) that puts the camera on the side `normal` points to, tilted `tilt`
/// degrees from it towards the horizon so that a dent shows its depth: the camera direction is
/// (sin a sin b, -sin a cos b, cos a) for view (a, b). A zero or non-finite normal gives gnuplot's 60, 30. Never throws.
Eigen::Vector2d picture_view(const Eigen::Vector3d& normal, double tilt = 30.0);

/// Writes `png` (a plain file name in an existing folder): the surface mesh.vertices + u as lit triangles coloured by
/// |u| in mm, `title` on top, the markers as labelled points; the camera looks along the area-weighted normal of the
/// triangles displaced by more than half the largest |u| (the dent), or of the whole surface when nothing moved.
/// u is #V by 3 (m). gnuplot runs in png's folder on generated file names only, which are removed afterwards.
/// Returns an error text (gnuplot missing or failing, a bad name), empty on success; never throws.
std::string write_surface_png(const std::filesystem::path& png, const SurfaceMesh& mesh,
                              const Eigen::Matrix<double, Eigen::Dynamic, 3>& u, const std::string& title,
                              const std::vector<PictureMarker>& markers = {});

}  // namespace organbem
