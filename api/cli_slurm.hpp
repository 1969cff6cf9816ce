// api/cli_slurm: `shpb slurm STUDY_ID --workers N ...`: writes a Slurm batch script whose array tasks
// each run `shpb worker --server URL --exit-when-idle` (the HTTP queue, runner/http_queue.hpp) and
// submits it with sbatch; --dry-run prints the script and touches nothing.
//
// The script: #SBATCH lines for the job name (shpb-study-ID), the array (0-N-1), one task with
// --cpus-per-task CPUs, the partition, time limit and memory when given, and each task's log
// DIR/shpb-study-ID-JOB_TASK.out; then one `exec` of this executable (so Slurm's SIGTERM at a time
// limit, scancel or preemption reaches the worker, which gives its run back uncounted; a SIGKILL loses
// the lease only, and the run is requeued when it expires). #SBATCH values cannot be quoted, so every
// one is checked against what Slurm accepts (a refused value is shown with its control characters
// escaped); the command line's words are single-quoted for the shell, except that $NAME and ${NAME}
// in --worker-data expand on the node ("/scratch/$USER/shpb"), each as "${NAME:?...}" so that an
// unset variable stops the task with its name instead of writing to a wrong folder. The default
// --worker-data is "${TMPDIR:-/tmp}/shpb-worker-$(id -un)-JOB" (JOB: the array's job id): one folder per
// user and job on each node. --lease above kMaxLease_s (what the server grants) is refused.
// The token never enters the script (sbatch stores scripts where other users may read them): the
// tasks read --token-file, a path on a file system the nodes share; a token file other users can read
// is refused (chmod 600), one its group can read is warned about; without one the tasks inherit
// $SHPB_TOKEN from sbatch's environment.
// Workers claim from the server's whole queue; STUDY_ID names the job and is checked on the server
// (it must exist; its unfinished runs are reported) unless --dry-run. A study with no queued or
// running run submits nothing and says so (exit 0, "job_id": null).
#pragma once

#include <cstdint>
#include <iosfwd>
#include <string>

#include "runner/scene_ops.hpp"

namespace CLI {
class App;
}

namespace shpb::api {

struct SlurmFlags {
  std::int64_t study = 0;     // STUDY_ID
  int workers = 2;            // --workers N: array tasks
  std::string partition;      // --partition P ("" = the cluster's default)
  std::string time;           // --time T ("" = the partition's default)
  std::string mem;            // --mem M ("" = the partition's default), Slurm's MB or K/M/G/T
  int cpus_per_task = 1;      // --cpus-per-task C
  std::string server;         // --server URL ("" = $SHPB_SERVER)
  std::string token_file;     // --token-file F (made absolute)
  std::string worker_data;    // --worker-data DIR: each node's scratch and packing cache ("" = per user and job)
  std::string dir = "slurm";  // --dir DIR: the script and the task logs
  double lease_s = 30;        // --lease S
  bool dry_run = false;
};
void declare_slurm(CLI::App& app, SlurmFlags& f);
int slurm_command(const SlurmFlags& f, std::ostream& out, std::ostream& err, const runner::SceneOps& ops);

// The batch script for these flags (checked), running `exe`; throws UsageError naming a bad flag.
std::string slurm_script(const SlurmFlags& f, const std::string& exe);

}  // namespace shpb::api
