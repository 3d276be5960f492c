"""Campaigns of crossings on Dask distributed: boards x seeds x scenarios x gaits, a results table, a report.

``aco-crawl campaign`` (aco_crawl.commands.campaign) is the command; the parts:

- :mod:`~aco_crawl.campaign.spec`: board specs (a file, a folder, a name in
  config/boards, the ``random:8x8:5:N`` generator) and the options expanded into
  :class:`~aco_crawl.campaign.spec.Task` s, one per crossing;
- :mod:`~aco_crawl.campaign.run`: one crossing as a task: a ROS domain id of its
  own on its machine, the crossing in a child process, its artefacts;
- :mod:`~aco_crawl.campaign.engine`: the tasks on Dask (a LocalCluster on
  loopback, or a running cluster), retries, progress, Ctrl-C;
- :mod:`~aco_crawl.campaign.results`: results.csv written as rows finish,
  ``--resume``, the Wilson 95 % interval, groups;
- :mod:`~aco_crawl.campaign.report`: report.md and its plots.
"""
