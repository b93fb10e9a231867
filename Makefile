.PHONY: demo test setup build stop bench

## Install what is missing, start PostGIS/Redis/API/worker/portal, run the demo video as a Celery job
demo:
	bash scripts/setup.sh
	.venv/bin/simt demo

## Run every test CI runs
test:
	bash scripts/setup.sh --test
	bash scripts/test.sh

setup:
	bash scripts/setup.sh

build:
	cd frontend && npm ci --no-audit --no-fund && npm run build

stop:
	.venv/bin/simt stop

bench:
	.venv/bin/python -m bench.run_all
