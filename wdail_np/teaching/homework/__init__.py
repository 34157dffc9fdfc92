"""Homework: the student writes the central derivations, pytest and ``grade`` check them, and
``train --homework DIR`` runs WDAIL with the student's functions in place of the package's.

    python -m wdail_np homework init [--dir notebooks/homework]   # the stubs, one file per chapter
    python -m wdail_np grade [CHAPTER] [--dir DIR]                 # the report card
    python -m wdail_np grade --dir A B C --csv grades.csv          # a class: the gradebook (GRADING.md)
    python -m wdail_np homework gradescope --out autograder.zip    # the container route (GRADING.md)
    python -m pytest tests/teaching/test_homework.py                        # the same, one test per function

From a notebook: ``from wdail_np.teaching.homework.workspace import check, grade, init``, then
``init(dir)``, ``grade(dir, "ch02")``, or ``check("tanh_backward", my_fn)`` for a function
written in a cell. Modules (about 3,400 lines, and 290 of stubs):

- ``templates/``: the stubs (ch01 backprop, ch02 double backprop, ch03 critic loss, ch04 PPO,
  ch06 BC, ch09 reward shapes); each raises NotImplementedError with a hint and its equation;
- ``tasks``: what each function is graded on, its public cases (float64, tanh, random
  non-trivial parameters, finite differences, the package's reference, the edge cases), and how
  its outputs are read (types and dtypes checked); ``hidden``: the hidden cases drawn from a
  seed; ``inputs``: what both are built from;
- ``mistakes``: the known-wrong variants a failing answer is compared with to name its mistake
  (``variants``: how they are built);
- ``locate``: where a wrong answer no known mistake explains is wrong (array, layer, factor);
- ``engine``: the checks and the diagnosis of one function's outcomes; ``report``: the card;
- ``sandbox``: a workspace graded by a fresh isolated interpreter of its own (``child``, which
  sends back only raw outputs, ``wire``), with time limits; ``processes``: that interpreter
  started, killed and swept for; ``outside``: files changed outside the copy;
- ``flags``: the copy flags (a static scan) and the class's similarity report;
- ``workspace``: init, loading the student's files, ``grade``, ``check``, ``load_workspace``;
- ``gradebook``: a class's workspaces at once, the CSVs (``points.json``: the points);
- ``gradescope``: the Gradescope autograder bundle and its run;
- ``reference``: every import of the package's own implementations, in one place.

**The student's code in a real run.** ``load_workspace(dir, TRAINING_FUNCTIONS)`` grades the
workspace and returns name -> function for what the student implemented and got right (an
implemented function that fails stops it with a one-line error naming it). The training code
takes that mapping as ``overrides``, passed down explicitly (never by patching module globals),
and of the package only the command line imports this subpackage:

- the critic (``Critic``) looks up ``wgan_gp_loss``; the package's loss in turn takes the
  double backprop (``input_gradient``, ``input_gradient_backward``) and ``gradient_penalty``;
- PPO looks up ``gae`` and passes ``clipped_surrogate`` and ``gaussian_log_prob_backward`` to
  ``ppo_loss_and_grads``;
- BC's training loop looks up ``bc_loss_and_grads``;
- ``train --homework`` wraps each of them (``experiments.overrides.guarded``): a call that raises
  or takes longer than ``--homework-timeout`` seconds ends the run naming the function, the
  last checkpoint kept;
- config.json and summary.json list the names the run used under "homework"
  (``experiments.overrides.homework_used``), and a resumed run needs the same ones again.
"""
