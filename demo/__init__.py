"""Demo seeding (`seed_demo`, `make_demo_data`, `make_demo_study`): the one place above the apps
it seeds; no app imports it."""
