"""The commands besides ``study run``: what the command line does, above the runner.

* :mod:`study.commands.init` -- ``study init``: a study folder to edit,
* :mod:`study.commands.models` -- ``study models``: the configured networks,
* :mod:`study.commands.survey` -- ``study forms``, ``serve``, ``responses export|import|withdraw|forget-panel``,
* :mod:`study.commands.report` -- ``study report``: one run's report, or a comparison of several,
* :mod:`study.commands.export` -- ``study export bids``: a run's recordings as a BIDS dataset,
* :mod:`study.commands.robot` -- ``study robot live|play``: a trained predictor or a trajectory on a Nao.

Each takes a loaded protocol (or protocol paths) and asks :mod:`study.runner`
where a stage writes and with which seed; :mod:`study.cli` only parses
arguments and prints.
"""
