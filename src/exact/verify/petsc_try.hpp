// Private (bpql_petsc): a PETSc call's error code turned into a Status, for the
// engine's functions that return Status (PETSc's own PetscCall returns a
// PetscErrorCode instead).
#pragma once

#include <petscsys.h>

#include <fmt/format.h>

#include "bpql/support/status.hpp"

/// Evaluates `call` (a PETSc function returning PetscErrorCode) and, when it
/// fails, returns from the enclosing function NumericalError("WHERE: CALL
/// failed (PETSc error N)"), `where` naming the option or engine the user chose
/// (a string literal).
#define BPQL_PETSC_TRY_IN(where, call)                                         \
  do {                                                                         \
    const PetscErrorCode bpql_petsc_error_ = (call);                           \
    if (bpql_petsc_error_ != 0)                                                \
      return ::bpql::Status::NumericalError(                                   \
          fmt::format("{}: {} failed (PETSc error {})", where, #call,          \
                      static_cast<int>(bpql_petsc_error_)));                   \
  } while (0)
