"""The insertion skill: the primitives (eq. 4-7) and the default preset's guided search and
recovery, the policy that sequences them, the simulated person who demonstrates, the way out of
the hole after a trial, and how a skill is doing at work."""
