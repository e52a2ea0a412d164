#pragma once
/// @file Contact constraints to tractions by the capacitance-matrix method on the deformation basis (James & Pai 1999).
#include <vector>

#include <Eigen/Core>

#include "organbem/organ_model.hpp"

namespace organbem {

/// How a tool's contact constrains a surface vertex.
enum class ContactKind {
  kFrictionless,  ///< Only the normal component is prescribed; tangential traction is zero; released if it would pull.
  kStick,         ///< The full 3-D displacement is prescribed (stick contact and grasped tissue).
};

/// One displacement constraint at a free, loadable vertex.
struct ContactConstraint {
  int vertex = -1;                                    ///< Mesh vertex index.
  int tool = 0;                                       ///< Caller's tool index (for reaction forces).
  ContactKind kind = ContactKind::kFrictionless;      ///< Constraint kind.
  Eigen::Vector3d target = Eigen::Vector3d::Zero();   ///< Displacement the BEM response must have there (m).
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< Unit tool-surface normal at the contact, pointing into the organ.
};

/// Result of a contact solve.
struct ContactSolution {
  Eigen::VectorXd x;                                  ///< Scaled unknowns (model layout), prescribed response included.
  std::vector<char> active;                           ///< Per constraint: kept (1) or released (0) by the active set.
  Eigen::Matrix<double, Eigen::Dynamic, 3> traction;  ///< Per constraint: nodal contact traction on the organ (Pa).
  int iterations = 0;                                 ///< Active-set iterations.
  bool converged = true;                              ///< False if the iteration cap was hit (counted as a warning).
};

/// Solves for the nodal tractions that meet the constraints: O(k^3 + n k) for k constraints, never a full re-solve.
///
/// Never throws: constraints on non-loadable or fixed vertices are dropped (active = 0) and counted by the caller.
ContactSolution solve_contact(const OrganModel& model, const std::vector<ContactConstraint>& constraints,
                              int max_iterations = 50);

/// Force (N) and torque (N m, about `center`) the organ exerts on tool `tool`: minus the integrated contact tractions.
void tool_reaction(const OrganModel& model, const std::vector<ContactConstraint>& constraints,
                   const ContactSolution& solution, int tool, const Eigen::Vector3d& center, Eigen::Vector3d& force,
                   Eigen::Vector3d& torque);

/// #V by 3 vertex displacement (m) from scaled unknowns (fixed vertices: their prescribed displacement).
Vertices vertex_displacement(const OrganModel& model, const Eigen::VectorXd& x);

}  // namespace organbem
