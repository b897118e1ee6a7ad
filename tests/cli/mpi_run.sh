# Sourced by the CLI tests under mpiexec (verify_petsc_cli_test.sh, verify_petsc_out_test.sh):
# run [mpiexec options...] COMMAND... runs under the launcher with the flags CMake found it
# takes (BPQL_MPIEXEC_FLAGS: Open MPI 4's -q, which Open MPI 5 refuses), within 120 s, and
# passes on the command's own stderr without the launcher's report blocks (the lines between
# two rules of dashes, "prterun detected that one or more processes exited with non-zero
# status": Open MPI 5 prints them whatever the flags), so that "one line on stderr" is the
# CLI's one line on either release. Needs $mpiexec and $work.
read -r -a mpi_flags <<<"${BPQL_MPIEXEC_FLAGS:---oversubscribe --allow-run-as-root}"
run() {
  timeout 120 "$mpiexec" "${mpi_flags[@]}" "$@" 2>"$work/.launcher-err"
  local rc=$?
  awk '/^-{20,}$/ { inside = !inside; next } !inside' "$work/.launcher-err" >&2
  return $rc
}
