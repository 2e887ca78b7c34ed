SHELL := /bin/bash
.PHONY: pytest fast install-tests postgres-tests type lint format doc doc-screenshots sb3-tests contrib-tests ci

pytest:
	python -m pytest

fast:
	python -m pytest -m "not slow"

# the wheel in fresh virtual environments (CI's own step, outside the full run's budget)
install-tests:
	python -m pytest -m install

# a PostgreSQL server of the tests' own (Debian's postgresql package; CI's own step, outside the full run's budget)
postgres-tests:
	python -m pytest -m postgres

type:
	mypy

lint:
	ruff check .
	ruff format --check .

format:
	ruff check --fix .
	ruff format .

doc:
	python -m sphinx -W --keep-going -b html docs docs/_build/html

# opt-in, slow: the docs in headless Chromium at 1280 px (needs Debian's chromium and `pip install playwright`)
doc-screenshots:
	python docs/screenshots.py

# opt-in, slow (12 min; pip install ale-py): every SB3 test file with RSReinforce, RSPPO, RSDQN, RSSAC and RSTD3 in their parents' places
sb3-tests:
	python tests/sb3_suite.py --json docs/results/sb3_suite.json

# opt-in, slow: every sb3-contrib test file with RSQRDQN and RSTQC in QR-DQN's and TQC's places
contrib-tests:
	python tests/sb3_suite.py --algos rsqrdqn rstqc --json docs/results/sb3_contrib_suite.json

ci:
	bash .ci/run
