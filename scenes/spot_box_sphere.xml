<!-- A box and a sphere resting on a ground plane under a spot light.
     The classic shadow-map test: two casters with contacts, curved and straight
     shadow boundaries. Written for shadowcheck. -->
<scene version="3.0.0">
    <sensor type="perspective" id="camera">
        <float name="fov" value="45"/>
        <string name="fov_axis" value="x"/>
        <float name="near_clip" value="0.1"/>
        <float name="far_clip" value="50"/>
        <transform name="to_world">
            <lookat origin="5.5, 4.5, 6.5" target="0, 0.4, 0" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="512"/>
            <integer name="height" value="384"/>
        </film>
    </sensor>

    <emitter type="spot" id="spot">
        <transform name="to_world">
            <lookat origin="-3.5, 5, 2.5" target="0, 0, 0" up="0, 0, 1"/>
        </transform>
        <float name="cutoff_angle" value="32"/>
        <float name="beam_width" value="28"/>
        <rgb name="intensity" value="60"/>
    </emitter>

    <shape type="rectangle" id="ground">
        <transform name="to_world">
            <scale value="4"/>
            <rotate x="1" angle="-90"/>
        </transform>
    </shape>

    <shape type="cube" id="box">
        <transform name="to_world">
            <scale x="0.6" y="0.6" z="0.6"/>
            <rotate y="1" angle="25"/>
            <translate x="-1" y="0.6" z="-0.6"/>
        </transform>
    </shape>

    <shape type="sphere" id="ball">
        <point name="center" x="1.1" y="0.7" z="0.6"/>
        <float name="radius" value="0.7"/>
    </shape>
</scene>
