#include "organbem/detail/cluster_tree.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <Eigen/Eigenvalues>

#include "organbem/error.hpp"

namespace organbem {

namespace {

// Splits nodes[index] (items order[begin, end)) recursively.
void split(ClusterTree& tree, const std::vector<Eigen::AlignedBox3d>& items, int index, int leaf_size) {
  const int begin = tree.nodes[index].begin, end = tree.nodes[index].end;
  Eigen::AlignedBox3d box;
  for (int p = begin; p < end; ++p) box.extend(items[tree.order[p]]);
  tree.nodes[index].box = box;
  if (end - begin <= leaf_size) return;
  // Principal axis of the centres (covariance eigenvector of the largest eigenvalue).
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (int p = begin; p < end; ++p) mean += items[tree.order[p]].center();
  mean /= end - begin;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (int p = begin; p < end; ++p) {
    const Eigen::Vector3d d = items[tree.order[p]].center() - mean;
    cov += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  Eigen::Vector3d axis = eig.eigenvectors().col(2);
  if (!axis.allFinite() || axis.norm() == 0.0) {  // degenerate: longest box edge
    Eigen::Index k = 0;
    box.sizes().maxCoeff(&k);
    axis = Eigen::Vector3d::Unit(k);
  }
  const int mid = begin + (end - begin) / 2;
  // Median by projection; ties by item index, so that the result does not depend on the library's nth_element.
  std::nth_element(tree.order.begin() + begin, tree.order.begin() + mid, tree.order.begin() + end, [&](int a, int b) {
    const double pa = axis.dot(items[a].center()), pb = axis.dot(items[b].center());
    return pa < pb || (pa == pb && a < b);
  });
  for (int c = 0; c < 2; ++c) {
    Cluster child;
    child.begin = c == 0 ? begin : mid;
    child.end = c == 0 ? mid : end;
    tree.nodes[index].child[c] = static_cast<int>(tree.nodes.size());
    tree.nodes.push_back(child);
    split(tree, items, tree.nodes[index].child[c], leaf_size);
  }
}

void partition(const ClusterTree& rows, const ClusterTree& cols, int r, int c, double eta, BlockSplit split,
               std::vector<BlockPair>& out) {
  const Cluster& a = rows.nodes[r];
  const Cluster& b = cols.nodes[c];
  if (admissible(a.box, b.box, eta)) {
    out.push_back({r, c, true});
    return;
  }
  if (a.leaf() && b.leaf()) {
    out.push_back({r, c, false});
    return;
  }
  const bool larger_rows = a.box.diagonal().norm() >= b.box.diagonal().norm();
  if (b.leaf() || (split == BlockSplit::larger && !a.leaf() && larger_rows)) {
    for (const int rc : a.child) partition(rows, cols, rc, c, eta, split, out);
  } else if (a.leaf() || split == BlockSplit::larger) {
    for (const int cc : b.child) partition(rows, cols, r, cc, eta, split, out);
  } else {
    for (const int rc : a.child)
      for (const int cc : b.child) partition(rows, cols, rc, cc, eta, split, out);
  }
}

}  // namespace

ClusterTree build_cluster_tree(const std::vector<Eigen::AlignedBox3d>& items, int leaf_size) {
  if (leaf_size < 1) throw Error("cluster tree: leaf size must be at least 1, got " + std::to_string(leaf_size));
  if (items.empty()) throw Error("cluster tree: no items");
  for (size_t i = 0; i < items.size(); ++i)
    if (items[i].isEmpty() || !items[i].min().allFinite() || !items[i].max().allFinite())
      throw Error("cluster tree: item " + std::to_string(i) + " has an empty or non-finite bounding box");
  ClusterTree tree;
  tree.order.resize(items.size());
  for (size_t i = 0; i < items.size(); ++i) tree.order[i] = static_cast<int>(i);
  Cluster root;
  root.end = static_cast<int>(items.size());
  tree.nodes.push_back(root);
  split(tree, items, 0, leaf_size);
  return tree;
}

bool admissible(const Eigen::AlignedBox3d& a, const Eigen::AlignedBox3d& b, double eta) {
  const double dist = std::sqrt(a.squaredExteriorDistance(b));
  const double diam = std::min(a.diagonal().norm(), b.diagonal().norm());
  return dist > 0.0 && diam <= eta * dist;
}

std::vector<BlockPair> build_block_partition(const ClusterTree& rows, const ClusterTree& cols, double eta,
                                             BlockSplit split) {
  if (!(eta > 0.0 && std::isfinite(eta)))
    throw Error("block partition: admissibility eta must be positive and finite, got " + error_number(eta));
  if (rows.nodes.empty() || cols.nodes.empty()) throw Error("block partition: empty cluster tree");
  std::vector<BlockPair> out;
  partition(rows, cols, 0, 0, eta, split, out);
  return out;
}

}  // namespace organbem
