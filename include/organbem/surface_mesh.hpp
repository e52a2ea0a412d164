#pragma once
/// @file Closed triangle surface mesh of an organ.
#include <Eigen/Core>

namespace organbem {

/// #V by 3 vertex positions (metres).
using Vertices = Eigen::Matrix<double, Eigen::Dynamic, 3>;
/// #F by 3 zero-based vertex indices per triangle, counter-clockwise seen from outside.
using Triangles = Eigen::Matrix<int, Eigen::Dynamic, 3>;

/// A triangle surface: positions and connectivity (one or more closed shells).
struct SurfaceMesh {
  Vertices vertices;    ///< #V by 3, metres.
  Triangles triangles;  ///< #F by 3, outward orientation.
};

}  // namespace organbem
