// topocoords/instantiate.hpp — compiles the step and the built-in QP solver once for a program
// (explicit instantiation definitions), for programs whose other translation units define
// TOPOCOORDS_EXTERN_TEMPLATES before including topocoords (step.hpp and qp/dual_active_set.hpp
// then declare these instantiations extern and compile none of the solve path themselves).
//
// Include this header in exactly one .cpp of the program, compiled with the same flags and
// definitions (NDEBUG, TOPOCOORDS_ENABLE_ENSURE, -march, Eigen's configuration) as the rest.
// It instantiates TopologyStepBase<S> (the step's solver-independent part), TopologyStep<S> and
// DualActiveSetSolver<S> for S = float, double and long double; define
// TOPOCOORDS_INSTANTIATE_SCALAR to one of them first to instantiate that Scalar only (three such
// files build in parallel). A TopologyStep<S, OtherSolver> then compiles only its solver and the
// few lines that call it; other Scalars stay header-only.
// docs/integration.md, "Compile time", has the figures and the CMake lines.
#pragma once

#include "topocoords/qp/dual_active_set.hpp"
#include "topocoords/step.hpp"

#ifdef TOPOCOORDS_INSTANTIATE_SCALAR
template class topocoords::DualActiveSetSolver<TOPOCOORDS_INSTANTIATE_SCALAR>;
template class topocoords::TopologyStepBase<TOPOCOORDS_INSTANTIATE_SCALAR>;
template class topocoords::TopologyStep<TOPOCOORDS_INSTANTIATE_SCALAR>;
#else
template class topocoords::DualActiveSetSolver<float>;
template class topocoords::DualActiveSetSolver<double>;
template class topocoords::DualActiveSetSolver<long double>;
template class topocoords::TopologyStepBase<float>;
template class topocoords::TopologyStepBase<double>;
template class topocoords::TopologyStepBase<long double>;
template class topocoords::TopologyStep<float>;
template class topocoords::TopologyStep<double>;
template class topocoords::TopologyStep<long double>;
#endif
