"""`mi field generate|show|check`, run in-process through the mi command line."""

import yaml

from mi_bringup.cli import main
from mi_sensor.field import field_from_dict, field_from_seed, load_field


def test_generate_prints_or_writes_the_seeded_field(tmp_path, capsys):
    assert main(['field', 'generate', '--seed', '9']) == 0
    assert field_from_dict(yaml.safe_load(capsys.readouterr().out)) == field_from_seed(9)
    out = tmp_path / 'f.yaml'
    assert main(['field', 'generate', '--seed', '9', '--out', str(out)]) == 0
    assert load_field(out) == field_from_seed(9)
    assert main(['field', 'generate', '--seed', '10', '--out', str(out)]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and 'exists' in error[0] and load_field(out).seed == 9
    assert main(['field', 'generate', '--seed', '10', '--out', str(out), '--overwrite']) == 0
    assert load_field(out).seed == 10


def test_check_reports_ok_or_one_line_error(tmp_path, capsys):
    out = tmp_path / 'f.yaml'
    main(['field', 'generate', '--seed', '2', '--out', str(out)])
    capsys.readouterr()
    assert main(['field', 'check', str(out)]) == 0
    assert capsys.readouterr().out.startswith(f'ok: {out}: 3 circles, 4 walls')
    out.write_text(out.read_text().replace('version: 1', 'version: 3'))
    assert main(['field', 'check', str(out)]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert error == [f'mi: error: {out}: version: expected 1, got 3']


def test_show_draws_a_png_from_a_file_or_a_seed(tmp_path):
    out = tmp_path / 'f.yaml'
    main(['field', 'generate', '--seed', '4', '--out', str(out)])
    for source in ([str(out)], ['--seed', '4']):
        png = tmp_path / f'{len(source)}.png'
        assert main(['field', 'show', *source, '--out', str(png)]) == 0
        assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and png.stat().st_size > 10_000
