// topocoords/topocoords.hpp — umbrella header: includes every public header of the library.
//
//   gli.hpp          segment_gli, segment_gli_gradient: the Gauss linking integral of eq. (1)
//   writhe.hpp       writhe_matrix, self_writhe_matrix, writhe, self_writhe, linking_number
//   distance.hpp     segment_distance, chain_distance, chain_box_distance, gli_far_bound
//   jacobian.hpp     gradients of writhe matrices: blocked, sparse, dense, chain rule to q
//   coordinates.hpp  TopologyCoordinates, topology_coordinates (eq. 2, 3, density) and Jacobian
//   desired.hpp      base_writhe_matrix (I), rotate_density (R), translate_center (Tr),
//                    scale_writhe (S), desired_writhe_matrix (eq. 4)
//   qp.hpp           QpProblem, QpSettings, QpResult, QpStatus, the solver concept
//   qp/dual_active_set.hpp  the built-in solver, solve_qp
//   parallel.hpp     ParallelSettings: the threads of the large writhe matrices
//   kinematics.hpp   kinematic trees, forward kinematics, point chains, their Jacobians
//   kinematics/models.hpp  ready-made trees: serial body, humanoid, octopus
//   step.hpp         TopologyStep: one frame of eq. (9) through any QP solver
//   configuration_space.hpp  VectorSpace and the concept of a configuration on a manifold
//                    (retract q ⊕ dq, difference q_b ⊖ q_a) for the keyframe helpers
//   interpolate.hpp  keyframe interpolation in topology space
//   loops.hpp        LoopSequence: a chain through a sequence of loops (eq. 10)
//   paths.hpp        Paths: named paths on skeletons and objects as the step's chains
//   keyframe.hpp     make_keyframe: keyframes authored by their topology coordinates
//   characters.hpp   Characters: several characters in one q, which of them move
//   drag.hpp         TopologyDrag: an end effector dragged while pairs keep their coordinates
#pragma once

#include "topocoords/version.hpp"
#include "topocoords/ensure.hpp"
#include "topocoords/gli.hpp"
#include "topocoords/parallel.hpp"
#include "topocoords/kernel_target.hpp"
#include "topocoords/writhe.hpp"
#include "topocoords/distance.hpp"
#include "topocoords/jacobian.hpp"
#include "topocoords/coordinates.hpp"
#include "topocoords/desired.hpp"
#include "topocoords/qp.hpp"
#include "topocoords/qp/dual_active_set.hpp"
#include "topocoords/kinematics.hpp"
#include "topocoords/kinematics/models.hpp"
#include "topocoords/step.hpp"
#include "topocoords/configuration_space.hpp"
#include "topocoords/interpolate.hpp"
#include "topocoords/paths.hpp"
#include "topocoords/keyframe.hpp"
#include "topocoords/characters.hpp"
#include "topocoords/drag.hpp"
#include "topocoords/loops.hpp"
