.PHONY: install lint format test test-slow bench

install:
	pip install torch==2.13.0 && pip install -e ".[dev]"

lint:
	ruff check . && ruff format --check .

format:
	ruff format . && ruff check --fix .

test:
	python -m pytest -q

test-slow:
	python -m pytest -q -m slow

bench:
	python benchmarks/env_throughput.py
