"""Progress messages go through `logging`: silent until a command asks for them, then one line each on stdout."""
import logging

from tdcr_lite import runtime


def test_a_command_shows_each_progress_message_once_on_the_current_stdout(capsys):
    logger = logging.getLogger("tdcr_lite.paper.some_stage")
    runtime.show_progress()
    runtime.show_progress()  # a second call adds no second handler
    logger.info("Table I: 15 pairs")
    logging.getLogger("studies.seeds").info("  augmented seed 0: 12.80 mm")
    logging.getLogger("distributed.worker").info("not ours")
    assert capsys.readouterr().out == "Table I: 15 pairs\n  augmented seed 0: 12.80 mm\n"


def test_the_main_job_s_second_process_hands_its_lines_over_without_showing_them(capsys):
    from tdcr_lite.paper import reproduce

    runtime.show_progress()
    with reproduce._captured() as lines:
        logging.getLogger("tdcr_lite.paper.sweeps").info("Fig. 3-5")
    logging.getLogger("tdcr_lite.paper.sweeps").info("after")
    assert lines == ["Fig. 3-5"] and capsys.readouterr().out == "after\n"
