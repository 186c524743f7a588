# The service at scale: the API, Celery workers holding the models, PostgreSQL, Redis and one volume for
# CCFG_HOME (meshes, caches, uploads, the admin key) shared by the API and the workers.
#   docker-compose up --build          # then: curl http://127.0.0.1:8000/readyz
#   docker-compose up --scale worker=3 # more workers
# The API's `ccfg up` migrates the store, loads the ontology, builds the catalog (once) and, without
# CCFG_ADMIN_KEYS, makes an admin key under /data and prints it once (docker-compose logs api).
x-ccfg-env: &ccfg-env
  CCFG_HOME: /data
  CCFG_DATABASE_URL: postgresql+psycopg://ccfg:${CCFG_POSTGRES_PASSWORD:-ccfg}@postgres:5432/ccfg
  CCFG_WORKER: celery
  CCFG_REDIS_URL: redis://redis:6379/0
  CCFG_ADMIN_KEYS: ${CCFG_ADMIN_KEYS:-}

services:
  api:
    build: .
    image: ccfg:latest
    command: ["ccfg", "up", "--host", "0.0.0.0", "--port", "8000"]
    environment: *ccfg-env
    ports:
      - "8000:8000"
    volumes:
      - ccfg-home:/data
    depends_on:
      postgres:
        condition: service_healthy
      redis:
        condition: service_healthy
    restart: unless-stopped

  worker:
    build: .
    image: ccfg:latest
    command: ["ccfg", "worker"]
    environment: *ccfg-env
    volumes:
      - ccfg-home:/data
    depends_on:
      api:
        condition: service_started
      redis:
        condition: service_healthy
    # the first start waits for the API to migrate the store: the worker retries until it can
    restart: unless-stopped

  postgres:
    image: postgres:16
    environment:
      POSTGRES_USER: ccfg
      POSTGRES_PASSWORD: ${CCFG_POSTGRES_PASSWORD:-ccfg}
      POSTGRES_DB: ccfg
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U ccfg -d ccfg"]
      interval: 5s
      timeout: 3s
      retries: 20
    restart: unless-stopped

  redis:
    image: redis:7
    command: ["redis-server", "--save", "", "--appendonly", "no"]
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 20
    restart: unless-stopped

volumes:
  ccfg-home:
  pgdata:
