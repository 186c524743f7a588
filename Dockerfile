# ccfg: the API (`ccfg up`) and the Celery worker (`ccfg worker`) from one image; see docker-compose.yml.
FROM python:3.11-slim

ENV PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1 CCFG_HOME=/data
# libgl1/libglib2.0-0: mujoco and pybullet's renderer; libgomp1: torch's OpenMP
RUN apt-get update \
    && apt-get install -y --no-install-recommends libgl1 libglib2.0-0 libgomp1 \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /app
COPY pyproject.toml README.md ./
COPY kg kg
COPY models models
COPY synthesis synthesis
COPY service service
COPY migrations migrations
# CPU torch: the service needs no GPU
RUN pip install --extra-index-url https://download.pytorch.org/whl/cpu . \
    && useradd --create-home --uid 1000 ccfg && mkdir -p /data && chown ccfg /data

USER ccfg
VOLUME ["/data"]
EXPOSE 8000
CMD ["ccfg", "up", "--host", "0.0.0.0", "--port", "8000"]
