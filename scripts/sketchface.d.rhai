module static;

fn builtin_rig() -> ?;

fn camera_preset(_: string) -> ?;

fn chain(_: array, _: bool) -> ?;

fn group(_: string) -> ?;

fn ict_rig() -> ?;

fn landmarks(_: string) -> ?;

fn loop_with_corners(_: array, _: array) -> ?;

fn range(_: int, _: int) -> ?;

fn rig(_: string) -> ?;

fn rig(_: string, _: string) -> ?;

fn spans(_: array) -> ?;

fn strokes(_: string) -> ?;

fn vertices(_: array) -> ?;


