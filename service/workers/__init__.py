"""The model half of the service: worker backends (in-process, Celery), their tasks, the touch-code model."""
