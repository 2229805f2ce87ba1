"""ptoid pipelines: file formats, batch, replay, reports and the CLI."""
