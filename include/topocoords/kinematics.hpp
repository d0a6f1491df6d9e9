// topocoords/kinematics.hpp — the kinematics folder in one include (the ready-made models are
// separate: topocoords/kinematics/models.hpp).
//
//   kinematics/tree.hpp         JointType, KinematicTree, KinematicState, forward_kinematics,
//                               link_point, center_of_mass
//   kinematics/point_chain.hpp  PointChain (which points form a chain), point_path, link_chain,
//                               chain_points
//   kinematics/jacobians.hpp    chain_jacobian, chain_jacobian_compact, point_jacobian,
//                               angular_jacobian, center_of_mass_jacobian
//
// A convenience: nothing below the step includes it. Docs: docs/kinematics.md.
#pragma once

#include "topocoords/kinematics/jacobians.hpp"
#include "topocoords/kinematics/point_chain.hpp"
#include "topocoords/kinematics/tree.hpp"
