"""A training run: learner + env + episode loop, with DIR/log.csv (one row per episode),
DIR/eval.csv (the greedy policy, every eval_every episodes), DIR/checkpoint.npz (atomic,
resumable), a progress bar, and DIR/table.bin at the end: the best greedy policy evaluated.

The run is a pure function of its RunConfig: the learner's random stream and the env seed of
episode k both derive from (seed, k) (common.episode_rng/env_seed), and over both simulators
which one episode k walks from k alone (RunConfig.episode_sim), so a resumed run writes
exactly the log and table of an uninterrupted one. Under a disturbance set (RunConfig.disturbances)
each training episode walks the env's draw from that seed, each greedy evaluation the set's
selection draws (one per selection robot and simulator), the finalists its confirmation draws.

One module per concern, beside the learners (bipedq.learners: the paper's algorithms):

| module | what |
|---|---|
| config | RunConfig, configs/*.toml, the learner it makes |
| checks | every field's type and range, checked before the first episode |
| logs | log.csv and eval.csv, atomic writes |
| checkpoint | checkpoint.npz, --init DIR, re-exporting a table |
| export | table.bin from a learner, greedy actions preserved by quantisation |
| selection | the finalists and the judges that choose table.bin's policy |
| episode_loop | one episode (Algorithms 1-2's loop) and one greedy walk of a learner |
| priors | the open-loop gait a family run starts from, and its settings |
| loop | train(): the episodes, the evaluations, Ctrl-C, the export |
"""
from bipedq.training.checkpoint import init_learner, read_checkpoint, reexport_table, save_checkpoint
from bipedq.training.config import (ALGO_TERRAINS, HYPER_CLASSES, RunConfig, hyper_fields,
                                    load_config_file, make_learner)
from bipedq.training.export import export_table
from bipedq.training.logs import EVAL_FIELDS, LOG_FIELDS, read_eval_log, read_log
from bipedq.training.loop import TrainSummary, train
from bipedq.training.selection import (Candidate, Finalists, Judgement, SelectionJudge, Walk,
                                       confirm_finalists, judge_greedy, mean_steps_ceiling)

__all__ = ["ALGO_TERRAINS", "HYPER_CLASSES", "EVAL_FIELDS", "LOG_FIELDS", "Candidate", "Finalists",
           "Judgement", "RunConfig", "SelectionJudge", "TrainSummary", "confirm_finalists",
           "export_table", "hyper_fields", "init_learner", "judge_greedy", "load_config_file",
           "make_learner", "mean_steps_ceiling", "read_checkpoint", "read_eval_log", "read_log",
           "reexport_table", "save_checkpoint", "train", "Walk"]
