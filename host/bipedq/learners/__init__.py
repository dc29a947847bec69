"""The learners of the paper: DAQ (Algorithm 1), CAQ (Algorithm 2) and KTL (Sec. III-B),
one readable file each, sharing the exploration rule and episode loop of common.py.
bipedq.training runs them with logs, checkpoints and the table export."""
