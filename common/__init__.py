"""What several apps use: worker liveness and recovery, the JSON error envelope, the busy-database
answer, throttles, HTTP ranges. It imports no app."""
