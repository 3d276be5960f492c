"""What test/ and bench/ share: the fuzz strategies and properties, the load runs, the test tiers.

Imported by the suite and the benchmarks as ``aco_crawl.testing.<module>``, never by a node;
``fuzz`` needs hypothesis, a test dependency (requirements.txt).
"""
