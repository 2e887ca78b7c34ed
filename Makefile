SHELL := /bin/bash
.PHONY: pytest fast type lint format doc ci

pytest:
	python -m pytest

fast:
	python -m pytest -m "not slow"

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

ci:
	bash .ci/run
