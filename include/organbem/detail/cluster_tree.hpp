#pragma once
/// @file Geometric cluster tree over items with bounding boxes, and the admissible block partition of two trees.
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace organbem {

/// One cluster: the items order[begin, end) of its tree and the union of their boxes.
struct Cluster {
  int begin = 0;              ///< First position in ClusterTree::order.
  int end = 0;                ///< One past the last position.
  int child[2] = {-1, -1};    ///< Children (indices into ClusterTree::nodes), -1 for a leaf.
  Eigen::AlignedBox3d box;    ///< Union of the items' boxes (units of the input).
  /// Number of items.
  int size() const { return end - begin; }
  /// True without children.
  bool leaf() const { return child[0] < 0; }
};

/// Binary cluster tree: root nodes[0]; each cluster split at the median along the principal axis of its item centres.
struct ClusterTree {
  std::vector<int> order;      ///< Tree position -> item index (a permutation of 0 .. #items - 1).
  std::vector<Cluster> nodes;  ///< Clusters, root first; children after their parent.
};

/// Builds the tree over items given by bounding boxes (a point, or the support of a basis function), splitting
/// clusters of more than leaf_size items; deterministic. Throws Error if leaf_size < 1, there are no items, or a box
/// is empty or not finite.
ClusterTree build_cluster_tree(const std::vector<Eigen::AlignedBox3d>& items, int leaf_size);

/// A leaf of the block cluster tree: a row cluster times a column cluster, low rank when admissible, else dense.
struct BlockPair {
  int row = 0;              ///< Row cluster (index into the row tree's nodes).
  int col = 0;              ///< Column cluster (index into the column tree's nodes).
  bool admissible = false;  ///< min(diam) <= eta dist with dist > 0.
};

/// Standard admissibility of two boxes: min(diam a, diam b) <= eta * dist(a, b) and dist(a, b) > 0.
bool admissible(const Eigen::AlignedBox3d& a, const Eigen::AlignedBox3d& b, double eta);

/// How an inadmissible pair of clusters is split.
enum class BlockSplit {
  both,    ///< Both clusters while both have children (the H-matrix of A).
  larger,  ///< The one with the larger box diagonal (the other when it is a leaf): a small cluster meets the largest
           ///< cluster it is far from (the compressed basis: a row sees a footprint of columns through few blocks).
};

/// Leaves of the block cluster tree of rows x cols: admissible pairs are kept whole, the others are split (`split`)
/// down to dense leaf x leaf blocks; they tile the matrix exactly once. Throws Error if eta is not positive and finite.
std::vector<BlockPair> build_block_partition(const ClusterTree& rows, const ClusterTree& cols, double eta,
                                             BlockSplit split = BlockSplit::both);

}  // namespace organbem
