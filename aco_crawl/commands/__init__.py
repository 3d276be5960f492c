"""Subcommands of the aco-crawl CLI (plan, crawl, study)."""
