"""Importing this module computes every task's cases and the reference's outcomes once
(``Task.prepared``). The grading's fork server (``sandbox``) imports it, so that each child
process starts with them instead of computing them again for every file it grades."""
from .tasks import TASKS

for _task in TASKS.values():
    _task.prepared
